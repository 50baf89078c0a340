"""A fleet on the emulated backend: one emulator per robot (each with a final-state file of its own),
and a run terminated mid-round leaves every robot's servos limp, wheels included."""

import json
import signal
import subprocess
import sys
from pathlib import Path

from backends.emulated import DEFAULT_CONFIG
from backends.emulated.config import write_variant
from tests.e2e.test_run_sim import wait_for_stage_3

MICRO = Path(__file__).parents[1] / "recording" / "micro.toml"


def test_a_terminated_emulated_fleet_leaves_every_robot_limp(tmp_path):
    config, final = write_variant(tmp_path, DEFAULT_CONFIG)
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "devlearn", "--backend", "emulated", "--config", str(config),
                             "--profile", str(MICRO), "--robots", "2", "--rerun", "off", "--out", str(run_dir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for_stage_3(proc, run_dir, 600)
    proc.send_signal(signal.SIGTERM)  # in stage 4's rounds: both bodies are playing
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "Traceback" not in err, err[-2000:]
    robot_1 = final.with_name(f"{final.stem}-robot1{final.suffix}")
    for state_file in (final, robot_1):
        state = json.loads(state_file.read_text())
        # Head, arm and the two wheel servos: every one with its torque off, the wheels told to stop.
        assert len(state) == 8 and all(s["torque_enable"] == 0 for s in state.values()), (state_file, state)
        assert sum(s["operating_mode"] == 1 and s["goal_velocity"] == 0 for s in state.values()) == 2, state
