"""`devlearn experiment run` + `report` end to end on a local Ray: interrupted (Ctrl-C) after the
first run, rerun (the finished run is skipped, the half-finished one resumes from its checkpoint,
the failing ones are recorded and the rest go on), reported; and a run made inside the experiment
gives the same figures as the same seed and profile run alone."""

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from exp_helpers import FIGURES, check_run_folder, cli, write_spec  # noqa: E402

# Two good runs and two that fail at once (a fixed wrist angle beyond the robot's wrist limits: the
# profile is valid on its own, so the spec passes, and the run refuses it when it meets the robot).
SPEC = """name = "e2e"
profile = "micro.toml"
seeds = [0]
curricula = ["developmental", "direct"]
[overrides]
"wrist_fixed" = [0.3, 3.0]
"""
GOOD = "wrist_fixed=0.3"
FIRST, SECOND = f"developmental-s0-{GOOD}", f"direct-s0-{GOOD}"


def interrupt_on(proc, line: str, timeout: float = 600) -> list[str]:
    """Read the driver's progress lines until ``line`` appears, then Ctrl-C it at once; returns the
    lines read. A pipe read wakes the moment the driver prints, so the interrupt lands while the
    second run is still going however busy the machine is (a poll of the folder, every 0.2 s,
    once missed that window on a loaded machine)."""
    guard = threading.Timer(timeout, proc.kill)  # a hang fails the test instead of holding the suite
    guard.start()
    seen: list[str] = []
    try:
        for text in proc.stderr:
            seen.append(text)
            if line in text:
                proc.send_signal(signal.SIGINT)
                return seen
    finally:
        guard.cancel()
    raise AssertionError(f"the driver exited before printing {line!r}: {''.join(seen)}")


def wait_for_no_runs_of(run_id: str, timeout: float = 30) -> list[str]:
    """Command lines of devlearn runs of ``run_id`` still alive after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        alive = []
        for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
            try:
                cmd = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if " -m devlearn " in cmd and f"/{run_id}" in cmd and "devlearn-experiment-" in cmd:
                alive.append(cmd)
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.5)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    root = tmp_path_factory.mktemp("exp")
    spec = write_spec(root / "spec", SPEC)
    out, alone = root / "out", root / "alone"
    # The same seed and profile, run alone, beside the experiment.
    standalone = subprocess.Popen(cli("--backend", "sim", "--profile", str(root / "spec" / "micro.toml"), "--seed", "0",
                                      "--rerun", "off", "--out", str(alone)),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = subprocess.Popen(cli("experiment", "run", str(spec), "--out", str(out), "--workers", "1"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The first run finishes; the second (direct) is interrupted after its first checkpoint.
    seen = interrupt_on(first, f"{SECOND}: stage 1 done, checkpoint saved")
    _, rest = first.communicate(timeout=120)
    first_err = "".join(seen) + rest
    orphans = wait_for_no_runs_of(SECOND)
    finished_before = (out / "runs" / FIRST / "report.json").read_bytes()
    checkpoint_before = json.loads((out / "runs" / SECOND / "checkpoint.json").read_text())["stage"]
    second = subprocess.run(cli("experiment", "run", str(spec), "--out", str(out)), capture_output=True, text=True,
                            timeout=900)
    report = subprocess.run(cli("experiment", "report", str(out)), capture_output=True, text=True, timeout=300)
    _, alone_err = standalone.communicate(timeout=900)
    assert standalone.returncode == 0, alone_err
    return {"out": out, "alone": alone, "first": first, "first_err": first_err, "second": second, "report": report,
            "finished_before": finished_before, "checkpoint_before": checkpoint_before, "orphans": orphans}


def test_ctrl_c_stops_the_workers_and_keeps_the_finished_run(experiment):
    assert experiment["first"].returncode == 130, experiment["first_err"]
    last = experiment["first_err"].strip().splitlines()[-1]
    assert "interrupted" in last and "1/4 finished runs kept" in last, last
    assert "[1/4 done, 0 failed, ETA" in experiment["first_err"]
    assert not experiment["orphans"], "a run went on after Ctrl-C"


def test_rerun_skips_the_finished_run_resumes_the_half_finished_and_records_failures(experiment):
    out, second = experiment["out"], experiment["second"]
    assert second.returncode == 1, second.stderr  # two runs failed
    assert "1 finished before, 1 to resume" in second.stderr
    assert (out / "runs" / FIRST / "report.json").read_bytes() == experiment["finished_before"]
    resumed = json.loads((out / "runs" / SECOND / "report.json").read_text())
    assert resumed["resumed_at_stage"] == experiment["checkpoint_before"] + 1
    for run, curriculum in ((FIRST, "developmental"), (SECOND, "direct")):
        check_run_folder(out / "runs" / run, curriculum)
    attempts = json.loads((out / "attempts.json").read_text())
    failed = {k: a for k, a in attempts.items() if a["result"] == "failed"}
    assert sorted(failed) == ["developmental-s0-wrist_fixed=3.0", "direct-s0-wrist_fixed=3.0"]
    for a in failed.values():
        assert len(a["error"].splitlines()) == 1 and "wrist_fixed: 3.0 outside" in a["error"], a["error"]
    assert "2/4 finished, 2 failed" in second.stderr.strip().splitlines()[-1]


def test_report_writes_the_six_figures_and_results_json(experiment):
    out = experiment["out"]
    assert experiment["report"].returncode == 0, experiment["report"].stderr
    for name in [*FIGURES, "sweep_wrist_fixed.png"]:
        assert (out / "figures" / name).stat().st_size > 10_000, name
    result = json.loads((out / "results.json").read_text())
    assert result["engine"]["name"] == "ray" and result["engine"]["nodes"] == 1 and result["engine"]["cpus"] >= 1
    assert result["runs"] == {"total": 4, "finished": 2, "failed": 2}
    assert [(g["curriculum"], g["n"]) for g in result["groups"]] == [("developmental", 1), ("direct", 1)]
    for g in result["groups"]:
        assert g["profile"] == "micro" and g["overrides"] == {"wrist_fixed": 0.3}
        for metric in ("near_body_test_error", "grasp_near_body", "grasp_mobile"):
            assert set(g["metrics"][metric]) == {"mean", "std", "n"} and g["metrics"][metric]["n"] == 1
    dev = result["groups"][0]["metrics"]
    report = json.loads((out / "runs" / FIRST / "report.json").read_text())
    assert dev["near_body_test_error"]["mean"] == report["networks"]["R1"]["test_error"]
    assert dev["hand_eye_epochs_below_0.05"]["n"] in (0, 1)
    text = (out / "results.md").read_text()
    assert "| near_body_test_error |" in text and "## Failed runs" in text
    assert "| Fig. 5: R1's near-body test error is below 0.1" in text


def _without_wall_times(obj):
    if isinstance(obj, dict):
        return {k: _without_wall_times(v) for k, v in obj.items() if k not in ("wall_s", "cpu_s")}
    if isinstance(obj, list):
        return [_without_wall_times(v) for v in obj]
    return obj


def test_a_run_inside_the_experiment_equals_the_same_run_alone(experiment):
    inside, alone = experiment["out"] / "runs" / FIRST, experiment["alone"]
    for png in sorted((alone / "figures").glob("*.png")):
        assert (inside / "figures" / png.name).read_bytes() == png.read_bytes(), png.name
    a, b = (json.loads((d / "report.json").read_text()) for d in (inside, alone))
    assert _without_wall_times(a) == _without_wall_times(b)
    ca, cb = (json.loads((d / "config.json").read_text()) for d in (inside, alone))
    assert ca["fingerprint"] == cb["fingerprint"] and ca["learner"] == cb["learner"]


def test_report_works_on_run_folders_copied_from_elsewhere(experiment, tmp_path):
    import shutil

    for run in (FIRST, SECOND):
        shutil.copytree(experiment["out"] / "runs" / run, tmp_path / "copied" / run)
    done = subprocess.run(cli("experiment", "report", str(tmp_path / "copied")), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "copied" / "results.json").read_text())
    assert result["runs"] == {"total": 2, "finished": 2, "failed": 0} and result["engine"] is None
    assert [(g["curriculum"], g["n"], g["overrides"]) for g in result["groups"]] == [("developmental", 1, {}),
                                                                                     ("direct", 1, {})]
