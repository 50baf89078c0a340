"""The local Ray of an experiment: its state in a folder of devlearn's own (never the shared
/tmp/ray, removed at the end), its workers at the driver's priority unless --nice says otherwise,
and SIGTERM stopping the runs as Ctrl-C does (one line, exit 143, the checkpoint kept)."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from exp_helpers import cli, write_spec  # noqa: E402


def test_local_ray_lives_in_its_own_folder_and_workers_run_at_the_given_niceness(monkeypatch):
    from devlearn.experiments.engine import RayEngine

    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")  # would send ray.init() to another cluster
    monkeypatch.delenv("RAY_worker_niceness", raising=False)
    engine = RayEngine(None, workers=1, nice=3)
    try:
        ray = engine.ray
        session = ray._private.worker._global_node.get_session_dir_path()
        assert engine.temp_dir and session.startswith(engine.temp_dir + "/"), session
        assert not session.startswith("/tmp/ray/")
        niceness = ray.get(ray.remote(num_cpus=1)(lambda: os.nice(0)).remote(), timeout=120)
        assert niceness == os.nice(0) + 3
        assert engine.info()["address"].startswith("127.0.0.1:")
        temp_dir = engine.temp_dir
    finally:
        engine.shutdown()
    assert not Path(temp_dir).exists()


def test_nice_out_of_range_is_one_line(tmp_path, capsys):
    from devlearn.app.cli import main

    spec = write_spec(tmp_path / "spec", 'profile = "micro.toml"\nseeds = [0]\ncurricula = ["direct"]\n')
    assert main(["experiment", "run", str(spec), "--out", str(tmp_path / "out"), "--nice", "20"]) == 2
    assert "--nice 20: expected 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_sigterm_stops_the_workers_in_one_line_and_keeps_the_checkpoint(tmp_path):
    spec = write_spec(tmp_path / "spec", 'name = "term"\nprofile = "micro.toml"\nseeds = [0]\n'
                                         'curricula = ["direct"]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen(cli("experiment", "run", str(spec), "--out", str(out), "--workers", "1"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    guard = threading.Timer(600, proc.kill)
    guard.start()
    seen = []
    try:
        for text in proc.stderr:
            seen.append(text)
            if "stage 1 done, checkpoint saved" in text:
                # A moment later the driver is waiting inside Ray (where it spends its time): a
                # handler that raised there came out as a SystemError.
                time.sleep(2.5)
                proc.send_signal(signal.SIGTERM)
                break
        rest = proc.stderr.read()
        proc.wait(timeout=120)
    finally:
        guard.cancel()
    err = "".join(seen) + rest
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "SystemError" not in err, err
    assert "terminated; runs stopped" in err.strip().splitlines()[-1], err
    run = out / "runs" / "direct-s0"
    assert json.loads((run / "checkpoint.json").read_text())["stage"] >= 0
    assert not (run / "report.json").exists()
