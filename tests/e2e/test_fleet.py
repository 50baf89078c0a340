"""`devlearn --robots N`: one learner, several simulated bodies, each in a Ray actor of its own."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.e2e.test_run_sim import learning_figures, wait_for_stage_3

MICRO = str(Path(__file__).parents[1] / "recording" / "micro.toml")


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


@pytest.fixture(scope="module")
def two_fleets(tmp_path_factory):
    """Two runs of two robots with one seed, started together: one goes through (recorded), the
    other is terminated (SIGTERM) during stage 4's rounds and resumed."""
    root = tmp_path_factory.mktemp("fleet")
    argv = ["--backend", "sim", "--profile", MICRO, "--robots", "2", "--seed", "3"]
    whole = subprocess.Popen(cli(*argv, "--out", str(root / "whole")), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    cut = subprocess.Popen(cli(*argv, "--rerun", "off", "--out", str(root / "cut")), stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    manifest = wait_for_stage_3(cut, root / "cut", 400)
    time.sleep(2.0)  # inside stage 4's rounds
    cut.send_signal(signal.SIGTERM)
    _, cut_err = cut.communicate(timeout=90)
    stopped_at = json.loads(manifest.read_text())["stage"]
    resumed = subprocess.run(cli("--resume", str(root / "cut")), capture_output=True, text=True, timeout=600)
    _, whole_err = whole.communicate(timeout=600)
    return {"root": root, "whole_rc": whole.returncode, "whole_err": whole_err, "cut_rc": cut.returncode,
            "cut_err": cut_err, "stopped_at": stopped_at, "resumed": resumed}


def report(run_dir: Path) -> dict:
    return json.loads((run_dir / "report.json").read_text())


def test_a_fleet_run_is_the_same_run_whether_or_not_it_was_killed_and_resumed(two_fleets):
    assert two_fleets["whole_rc"] == 0, two_fleets["whole_err"][-2000:]
    assert two_fleets["cut_rc"] != 0 and two_fleets["stopped_at"] == 2  # stopped in stage 4, before its checkpoint
    assert two_fleets["resumed"].returncode == 0, two_fleets["resumed"].stderr[-2000:]
    whole, cut = report(two_fleets["root"] / "whole"), report(two_fleets["root"] / "cut")
    assert whole["fleet"] == {"robots": 2} and cut["resumed_at_stage"] == 3
    # Same samples merged in the same order: the same learning, digit for digit, across processes.
    assert learning_figures(cut) == learning_figures(whole)


def test_the_second_body_played_tries(two_fleets, tmp_path):
    """The fleet's pools are not the one-robot run's: the other body's samples are in them."""
    import numpy as np

    one = tmp_path / "one"
    done = subprocess.run(cli("--backend", "sim", "--profile", MICRO, "--seed", "3", "--rerun", "off", "--out",
                              str(one)), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    alone, fleet = (np.load(d / "pools" / "hand_eye.npz")["inputs"] for d in (one, two_fleets["root"] / "whole"))
    assert len(alone) == len(fleet)
    # Robot 0 plays the first try of every round: the fleet's samples 0, 2, 4... are robot 0's own
    # (the same first babble as the lone robot's), the others come from robot 1's world.
    np.testing.assert_array_equal(fleet[0], alone[0])
    assert not np.array_equal(fleet, alone)
    assert "robots" not in json.loads((one / "config.json").read_text())  # one robot: the config as before


def test_the_recording_has_a_timeline_per_robot_and_the_driver_robot_s_tries_whole(two_fleets):
    """Each body's tries on its own timeline; the export's tries are robot 0's, each with the eyes'
    images taken during it (robot 0 plays its try after the try begins on the recording)."""
    from rerun.chunk import RrdReader

    from devlearn.recording.rerun_tries import read_tries

    rrd = two_fleets["root"] / "whole" / "recording.rrd"
    entities = {chunk.entity_path for chunk in RrdReader(str(rrd)).stream()}
    for robot in (0, 1):
        assert {f"/fleet/robot_{robot}/tries", f"/fleet/robot_{robot}/hand_eye",
                f"/fleet/robot_{robot}/near_body"} <= entities, sorted(e for e in entities if "fleet" in e)
    stages = {s["constraint"]: s for s in report(two_fleets["root"] / "whole")["stages"]}
    babbles = [t for t in read_tries(rrd) if t.game == "hand_eye"]
    # Robot 0 plays the first try of every round: the odd-numbered of the stage's tries.
    assert len(babbles) == (stages["shoulder_elbow"]["tries"] + 1) // 2
    assert sum(any(f.in_try for f in t.frames) for t in babbles) >= 0.9 * len(babbles)


def test_a_physical_fleet_and_a_fleet_of_none_are_refused(tmp_path):
    for argv, says in ((["--backend", "serial", "--robots", "2"], "a physical fleet is out of scope"),
                       (["--robots", "0"], "--robots 0: need at least 1")):
        done = subprocess.run(cli(*argv, "--out", str(tmp_path / "never")), capture_output=True, text=True,
                              timeout=60)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and says in lines[0], done.stderr
    assert not (tmp_path / "never").exists()


def test_evaluate_plays_its_games_on_every_body(two_fleets):
    run_dir = two_fleets["root"] / "whole"
    done = subprocess.run(cli("evaluate", "--run", str(run_dir), "--robots", "2", "--trials", "2", "--seed", "9"),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads((run_dir / "evaluation-s9.json").read_text())["evaluation"]
    for game in ("near_body", "mobile"):
        attempts = result[game]["attempts"]
        # One trial on each body, each in a world of its own: two toys in two places.
        assert result[game]["trials"] == len(attempts) == 2 and attempts[0]["placement"] != attempts[1]["placement"]
    closed = subprocess.run(cli("evaluate", "--run", str(run_dir), "--robots", "2", "--loop", "closed"),
                            capture_output=True, text=True, timeout=120)
    lines = closed.stderr.strip().splitlines()
    assert closed.returncode == 2 and len(lines) == 1 and "evaluate it with --robots 1" in lines[0]


def descends_from(pid: int, ancestor: int) -> bool:
    while pid > 1:
        if pid == ancestor:
            return True
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat.rsplit(")", 1)[1].split()[1])  # the parent's pid, after the (command) field
    return False


def test_a_body_that_dies_stops_the_run_in_one_line_and_the_run_resumes(tmp_path):
    out = tmp_path / "r"
    run = subprocess.Popen(cli("--backend", "sim", "--profile", MICRO, "--robots", "2", "--rerun", "off", "--out",
                               str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    manifest = wait_for_stage_3(run, out, 400)
    # Robot 1's actor process (Ray titles it after its class), killed as a crash would: this run's
    # only (its Ray's processes descend from it), never another run's on the same machine.
    found = [pid for pid in subprocess.run(["pgrep", "-f", "ray::BodyWorker"], capture_output=True,
                                           text=True).stdout.split() if descends_from(int(pid), run.pid)]
    assert found, "no body actor of this run found"
    for pid in found:
        subprocess.run(["kill", "-9", pid])
    _, err = run.communicate(timeout=120)
    last = err.strip().splitlines()[-1]
    assert run.returncode == 1 and last.startswith("devlearn: learning stopped: fleet: robot 1 of 2 failed ("), err
    assert len(last) < 200 and "its worker process has died" in last, last  # Ray's first sentence only
    assert json.loads(manifest.read_text())["stage"] >= 2  # the checkpoints are kept
    resumed = subprocess.run(cli("--resume", str(out)), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0 and (out / "report.json").is_file(), resumed.stderr[-2000:]
