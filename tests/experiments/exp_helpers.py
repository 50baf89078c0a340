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

