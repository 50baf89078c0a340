"""The main job end to end on the simulated robot: `devlearn --backend sim` with a tiny profile."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.recording.helpers import Recording

TINY = str(Path(__file__).with_name("tiny.toml"))
STAGES = ["visual_resolution", "eye_joint", "shoulder_elbow", "wrist_gripper", "wheel"]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


def wait_for_stage_3(proc: subprocess.Popen, run_dir: Path, timeout_s: float) -> Path:
    """The run's checkpoint manifest, once it holds stage 3 (the run still going)."""
    manifest = run_dir / "checkpoint.json"
    deadline = time.monotonic() + timeout_s
    while not (manifest.exists() and json.loads(manifest.read_text())["stage"] >= 2):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "stage 3 did not finish in time"
        time.sleep(0.2)
    return manifest


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """One run, terminated (SIGTERM) during stage 4, then resumed to the end."""
    out = tmp_path_factory.mktemp("run") / "r"
    proc = subprocess.Popen(cli("--backend", "sim", "--profile", TINY, "--out", str(out), "--seed", "4"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    manifest = wait_for_stage_3(proc, out, 300)
    time.sleep(1.0)  # inside stage 4: its sample collection takes several seconds
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    before = json.loads(manifest.read_text())
    resumed = subprocess.run(cli("--backend", "sim", "--resume", str(out)), capture_output=True, text=True,
                             timeout=600)
    return {"dir": out, "killed_rc": proc.returncode, "killed_err": err, "before": before, "resumed": resumed}


@pytest.fixture(scope="module")
def run_dir(killed_and_resumed):
    assert killed_and_resumed["resumed"].returncode == 0, killed_and_resumed["resumed"].stderr
    return killed_and_resumed["dir"]


def test_sigterm_stops_with_one_line_and_keeps_the_checkpoint_of_stage_three(killed_and_resumed):
    assert killed_and_resumed["killed_rc"] == 143, killed_and_resumed["killed_err"]
    assert "terminated; robot stopped and disabled" in killed_and_resumed["killed_err"].strip().splitlines()[-1]
    assert killed_and_resumed["before"]["stage"] == 2, "the checkpoint must be the one after stage 3"


def test_resume_finishes_without_redoing_stages_one_to_three(killed_and_resumed, run_dir):
    report = json.loads((run_dir / "report.json").read_text())
    assert report["resumed_at_stage"] == 3
    for old, new in zip(killed_and_resumed["before"]["results"], report["stages"][:3], strict=True):
        assert old["G"] == new["G"] and old["wall_s"] == new["wall_s"]


def test_report_has_five_stages_in_order_and_the_evaluation(run_dir):
    report = json.loads((run_dir / "report.json").read_text())
    assert [s["constraint"] for s in report["stages"]] == STAGES
    for stage in report["stages"]:
        assert stage["epochs"] >= 1 and stage["samples"] >= 1 and stage["wall_s"] >= 0
        assert stage["G"][0] > report_phi(run_dir), f"{stage['constraint']} started below phi: learned nothing"
    for stage in report["stages"][2:]:  # the collecting stages say how many tries their samples took
        assert stage["tries"] >= stage["samples"] and isinstance(stage.get("outcomes", {}), dict)
    # Fixation and saccade saturate even on the tiny profile, fixation only once at native resolution:
    # every constraint is lifted at the end, the visual resolution's included.
    assert report["stages"][0]["saturated"] and report["stages"][1]["saturated"]
    assert json.loads((run_dir / "checkpoint.json").read_text())["extra"]["lifted"] == STAGES
    assert report["tracking"]["fixations"] > report["tracking"]["failed"] >= 0
    assert report["tracking"]["looks"] > report["tracking"]["fixations"]
    assert set(report["networks"]) == {"R1", "R2"}
    assert 0 < report["cpu_s"] < 3600
    for net in report["networks"].values():
        assert net["test_samples"] >= 1 and 0 <= net["test_error"] < 1
    assert set(report["evaluation"]) == {"near_body", "mobile"}
    assert all(e["trials"] == 1 for e in report["evaluation"].values())


def report_phi(run_dir: Path) -> float:
    return json.loads((run_dir / "config.json").read_text())["learner"]["lcas"]["phi"]


def test_run_folder_holds_networks_pools_figures_and_config(run_dir):
    for rel in ("config.json", "checkpoint.json", "networks/R1.npz", "networks/R2.npz", "pools/near_body.npz",
                "pools/mobile.npz", "figures/training_curves.png", "figures/test_errors.png",
                "figures/developmental_vs_direct.png", "recording.rrd"):
        assert (run_dir / rel).is_file(), rel


def test_recording_reads_back_with_images_scalars_and_events(run_dir):
    from rerun.chunk import RrdReader

    columns: dict[str, set[str]] = {}
    for chunk in RrdReader(str(run_dir / "recording.rrd")).stream().to_chunks():
        columns.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    assert any("Image" in c for c in columns.get("/camera/left/image", ())), columns.get("/camera/left/image")
    assert any(c.startswith("Scalars:") for cols in columns.values() for c in cols)
    assert "TextLog:text" in columns.get("/events", ()), sorted(columns)[:30]
    assert any(p.startswith("/lcas/") for p in columns), sorted(columns)[:30]


@pytest.mark.parametrize("argv, needle", [
    (["--profile", "nosuch"], "unknown profile 'nosuch'"),
    (["--backend", "moon"], "invalid choice: 'moon'"),
    (["--resume", "/nonexistent/run"], "not a devlearn run folder"),
    (["--rerun", "sideways"], "--rerun sideways"),
])
def test_bad_input_is_one_line_and_exit_2(argv, needle):
    proc = subprocess.run(cli(*argv), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_a_toy_the_eyes_cannot_tell_from_the_floor_stops_the_run_with_what_to_change(tmp_path):
    """Three tries, each named, then one line and exit 1, before anything is learned."""
    config = (Path(__file__).parents[2] / "config" / "sim.toml").read_text()
    config = config.replace("toy_color = [1.0, 0.863, 0.0]", "toy_color = [0.35, 0.42, 0.5]\ntoy_color_seeded = false")
    (tmp_path / "grey-toy.toml").write_text(config)
    out = tmp_path / "run"
    proc = subprocess.run(cli("--backend", "sim", "--config", str(tmp_path / "grey-toy.toml"), "--profile", TINY,
                              "--out", str(out), "--rerun", "off"), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert "appearance: the toy put in the hand was not seen" in last and "colour unlike the floor" in last
    assert sum("appearance, try" in line for line in proc.stderr.splitlines()) == 3
    assert not (out / "checkpoint.json").exists()


def test_evaluate_plays_new_games_with_the_learned_skills(run_dir):
    proc = subprocess.run(cli("evaluate", "--run", str(run_dir), "--trials", "1", "--seed", "11"),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((run_dir / "evaluation-s11.json").read_text())
    assert {k: v["trials"] for k, v in result["evaluation"].items()} == {"near_body": 1, "mobile": 1}
    assert "near_body: " in proc.stdout and "mobile: " in proc.stdout


def test_evaluate_closes_the_loop_on_the_hand_marker(run_dir):
    proc = subprocess.run(cli("evaluate", "--run", str(run_dir), "--trials", "2", "--seed", "12", "--loop", "closed",
                              "--rerun", "save"), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((run_dir / "evaluation-s12-loop-closed.json").read_text())
    recording = Recording(run_dir / "evaluation-s12-loop-closed.rrd")
    assert recording.rows["/closed_loop/above_error"], "each look at the marker is a point of its error"
    assert recording.rows["/camera/left/ball"], "the detections, the marker's among them"
    assert result["loop"] == "closed" and result["hand"]["poses"] >= 12
    assert abs(result["hand"]["marker_hue_deg"] - 180) < 10, "the marker's cyan, learned from the arm moving"
    near = result["evaluation"]["near_body"]
    assert near["trials"] == 2 and len(near["attempts"]) == 2
    assert all(a["placement"] is not None for a in near["attempts"])


def robot_without_marker(folder: Path) -> Path:
    """The shipped sim robot with its [robot.marker] table taken out: a body file beside a sim file."""
    shipped = Path(__file__).resolve().parents[2] / "config"
    body = (shipped / "body.toml").read_text()
    start = body.index("[robot.marker]")
    (folder / "body.toml").write_text(body[:start] + body[body.index("\n[", start):])
    sim = (shipped / "sim.toml").read_text().replace('extends = "devlearn:body.toml"', 'extends = "body.toml"')
    (folder / "sim.toml").write_text(sim)
    return folder / "sim.toml"


@pytest.fixture(scope="module")
def direct_run(tmp_path_factory):
    """A run of the direct curriculum, on a robot without a hand marker (its grasps stay open loop)."""
    root = tmp_path_factory.mktemp("direct")
    out = root / "r"
    proc = subprocess.run(cli("--backend", "sim", "--config", str(robot_without_marker(root)), "--profile", TINY,
                              "--out", str(out), "--seed", "2", "--curriculum", "direct", "--rerun", "off"),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


def test_closed_loop_on_a_robot_without_a_marker_is_one_line_and_exit_2(direct_run):
    proc = subprocess.run(cli("evaluate", "--run", str(direct_run), "--trials", "1", "--loop", "closed"),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--loop closed: the robot of" in lines[0] and "has no hand marker" in lines[0]


def test_direct_curriculum_learns_r1_without_the_hand_eye_stage(direct_run):
    report = json.loads((direct_run / "report.json").read_text())
    assert report["curriculum"] == "direct"
    assert [s["constraint"] for s in report["stages"]] == STAGES
    hand_eye, near = report["stages"][2], report["stages"][3]
    assert (hand_eye["epochs"], hand_eye["samples"], hand_eye["G"]) == (0, 0, [])
    assert near["epochs"] >= 1 and near["samples"] >= 1
    assert report["comparison"]["developmental"] is None and report["comparison"]["direct"] == near["G"]
    assert not (direct_run / "pools/hand_eye.npz").exists()
    assert set(report["evaluation"]) == {"near_body", "mobile"}
    assert (direct_run / "figures/developmental_vs_direct.png").is_file()


def test_resume_refuses_another_curriculum(direct_run):
    proc = subprocess.run(cli("--resume", str(direct_run), "--curriculum", "developmental"),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "the run used --curriculum direct, not developmental" in proc.stderr.strip().splitlines()[-1]


def learning_figures(report: dict) -> dict:
    """What a run learned, without wall times and the process's own counters."""
    return {"stages": [{k: v for k, v in s.items() if k != "wall_s"} for s in report["stages"]],
            "networks": report["networks"], "comparison": report["comparison"], "evaluation": report["evaluation"]}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The killed run's twin, uninterrupted (in-process), with a copy of its folder after every
    checkpoint: each copy is what a kill during the next stage leaves behind."""
    import shutil

    import devlearn.runs.checkpoint as ck
    from devlearn.app.cli import main

    base = tmp_path_factory.mktemp("uninterrupted")
    real = ck.CheckpointStore.save

    def save_and_copy(self, stage, *args, **kwargs):
        path = real(self, stage, *args, **kwargs)
        shutil.copytree(self.run_dir, base / f"after-stage-{stage + 1}")
        return path

    ck.CheckpointStore.save = save_and_copy
    try:
        assert main(["--profile", TINY, "--out", str(base / "full"), "--seed", "4", "--rerun", "off"]) == 0
    finally:
        ck.CheckpointStore.save = real
    return base


def test_a_sigterm_in_stage_four_and_a_resume_give_the_uninterrupted_figures(run_dir, uninterrupted):
    full = json.loads((uninterrupted / "full" / "report.json").read_text())
    resumed = json.loads((run_dir / "report.json").read_text())
    assert learning_figures(resumed) == learning_figures(full)


@pytest.mark.parametrize("stage", [1, 2, 4, 5])
def test_a_kill_after_any_stage_and_a_resume_give_the_uninterrupted_figures(uninterrupted, stage):
    from devlearn.app.cli import main

    folder = uninterrupted / f"after-stage-{stage}"
    assert main(["--resume", str(folder), "--rerun", "off"]) == 0
    full = json.loads((uninterrupted / "full" / "report.json").read_text())
    resumed = json.loads((folder / "report.json").read_text())
    assert resumed["resumed_at_stage"] == stage
    assert learning_figures(resumed) == learning_figures(full)
    # Counters accumulate over both processes: the same commands clamped as in the uninterrupted run.
    assert resumed["safety"] == full["safety"]


def test_a_finished_run_is_not_resumed_and_its_report_is_kept(run_dir):
    report = (run_dir / "report.json").read_bytes()
    proc = subprocess.run(cli("--resume", str(run_dir)), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "the run is finished" in proc.stderr.strip().splitlines()[-1]
    assert (run_dir / "report.json").read_bytes() == report


def test_run_files_are_0644_under_the_usual_umask(run_dir):
    for rel in ("report.json", "config.json", "checkpoint.json", "networks/R1.npz", "pools/near_body.npz"):
        assert (run_dir / rel).stat().st_mode & 0o777 == 0o644, rel
