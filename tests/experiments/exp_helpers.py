"""Shared helpers of the experiment tests (imported by path: the suite runs with --import-mode=importlib)."""

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
# Every run folder an experiment brings back holds these (the recording only when asked).
RUN_FILES = ["config.json", "report.json", "checkpoint.json", "networks/R1.npz", "networks/R2.npz",
             "pools/hand_eye.npz", "pools/near_body.npz", "pools/mobile.npz", "figures/training_curves.png",
             "figures/hand_eye_near_body.png", "figures/developmental_vs_direct.png", "figures/mobile_r2.png",
             "figures/test_errors.png"]
FIGURES = ["fig4.png", "fig5.png", "fig7.png", "fig9.png", "fig10.png", "sample_efficiency.png"]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


def write_spec(folder: Path, text: str) -> Path:
    """A spec beside a copy of the micro profile (the spec names it as "micro.toml")."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "micro.toml").write_text((HERE / "micro.toml").read_text())
    path = folder / "spec.toml"
    path.write_text(text)
    return path


def check_run_folder(folder: Path, curriculum: str) -> None:
    missing = [f for f in RUN_FILES if not (folder / f).is_file() and not (curriculum == "direct" and
                                                                            f == "pools/hand_eye.npz")]
    assert not missing, f"{folder}: missing {missing}"
    manifest = json.loads((folder / "checkpoint.json").read_text())
    assert manifest["stage"] == 4 and all((folder / f["path"]).is_file() for f in manifest["files"].values())
    assert json.loads((folder / "report.json").read_text())["curriculum"] == curriculum


STAGES = ["visual_resolution", "eye_joint", "shoulder_elbow", "wrist_gripper", "wheel"]


def fake_run(root: Path, run_id: str, curriculum: str, seed: int, near_error: float, gap: float, tries: int,
             train_error: float | None = None) -> None:
    """A run folder with the report.json fields aggregation reads (values chosen by the test)."""
    hand_eye = [0.2, 0.04, 0.03 + seed * 0.001] if curriculum == "developmental" else []
    stages = []
    for name in STAGES:
        g = hand_eye if name == "shoulder_elbow" else [0.1, near_error] if name == "wrist_gripper" else [0.5, 0.01]
        st = {"constraint": name, "ability": name, "saturated": True, "epochs": len(g), "samples": 10,
              "G_final": g[-1] if g else None, "wall_s": 1.0, "G": g}
        if name in ("shoulder_elbow", "wrist_gripper", "wheel") and g:
            st["tries"] = tries
        if name == "wrist_gripper" and train_error is not None:
            st["train_error"] = [0.1, train_error]
        stages.append(st)
    comparison = ({"developmental": hand_eye + [0.1, near_error], "direct": [0.2, 0.1, 0.05, 0.04, near_error - gap],
                   "lifted_at_epoch": 3} if curriculum == "developmental" else
                  {"developmental": None, "direct": [0.1, near_error], "lifted_at_epoch": 0})
    report = {"curriculum": curriculum, "profile": "p", "seed": seed, "wall_s": 5.0, "stages": stages,
              "networks": {"R1": {"test_error": near_error, "per_sample_error": [near_error, 0.2]},
                           "R2": {"test_error": 0.02, "per_sample_error": [0.02]}},
              "comparison": comparison,
              "evaluation": {"near_body": {"success_rate": 1.0}, "mobile": {"success_rate": 0.5}}}
    folder = root / run_id
    folder.mkdir(parents=True)
    (folder / "report.json").write_text(json.dumps(report))
    (folder / "config.json").write_text(json.dumps({"learner": {"near_body": {"train_samples": 8,
                                                                               "test_samples": 2}}}))
