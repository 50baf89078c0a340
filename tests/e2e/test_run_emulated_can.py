"""A run of ``devlearn --backend emulated`` with the wheels on ODrive nodes on CAN (emulated by the
backend, on the host clock like the servos), one of which falls silent mid-run: a cable pulled.
The CAN supervisor latches the fault and the next health poll stops the run, whichever stage it is
in: one line naming the node and what to check, every servo limp, the finished stages kept."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from backends.emulated import DEFAULT_CONFIG

PROFILE = Path(__file__).with_name("tiny_emulated.toml")
# A guard against a hang, not a timing target (emulated time does not race the wall).
RUN_S = 900
# Emulated seconds: on this profile, after three stages (about 15 s), during near-body grasping, while
# the wheels are not in use but watched (their supervisor, the robot's health poll).
SILENT_AFTER_S = 20.0


def odrive_config(tmp: Path, channel: str) -> tuple[Path, Path]:
    """config/emulated.toml with the wheels moved to ODrive nodes 0 and 1 on a virtual CAN channel, node 1
    falling silent at SILENT_AFTER_S, and the servos' final state written to a file."""
    final = tmp / "final-state.json"
    text = DEFAULT_CONFIG.read_text().replace('wheels = "dynamixel"', 'wheels = "odrive"')
    text, n = re.subn(r"(?m)^# final_state = .*$", f"final_state = {json.dumps(str(final))}", text)
    assert n == 1
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("m1 = {", "m2 = {")))
    text += (f'\n[can]\ninterface = "virtual"\nchannel = "{channel}"\nbitrate = 250000\n'
             "[can.motors.m1]\nnode_id = 0\ndirection = 1\n[can.motors.m2]\nnode_id = 1\ndirection = -1\n"
             f'\n[[emulator.faults.events]]\nkind = "can_silent"\nafter_s = {SILENT_AFTER_S}\nid = 1\n')
    path = tmp / "emulated.toml"
    path.write_text(text)
    return path, final


def fast_profile(tmp: Path) -> Path:
    """The tiny profile on the fewest reach samples it allows (the run ends early anyway)."""
    text = PROFILE.read_text()
    text = re.sub(r"(?m)^train_samples = .*$", "train_samples = 4", text)
    text = re.sub(r"(?m)^test_samples = .*$", "test_samples = 2", text)
    text = re.sub(r"(?m)^centres = 6$", "centres = 4", text)
    path = tmp / "fast.toml"
    path.write_text(text)
    return path


def test_a_can_node_silent_mid_run_ends_it_with_one_line_torque_off_and_the_checkpoint_kept(tmp_path):
    from devlearn.runs.checkpoint import CheckpointStore

    config, final = odrive_config(tmp_path, f"run-{tmp_path.name}")
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "devlearn", "--backend", "emulated", "--config", str(config),
                           "--profile", str(fast_profile(tmp_path)), "--out", str(run), "--rerun", "off"],
                          capture_output=True, text=True, timeout=RUN_S)
    err = proc.stderr
    assert proc.returncode == 1, err[-3000:]
    last = err.strip().splitlines()[-1]
    assert re.search(r"ODrive node 1 \(m2\): silent: no heartbeat for 0\.\d+ s .*check its power, the CAN wiring",
                     last), last
    assert "Traceback" not in err
    state = json.loads(final.read_text())
    servos = {i: s["torque_enable"] for i, s in state.items() if not i.startswith("odrive")}
    assert servos == {i: 0 for i in ("1", "2", "3", "4", "5", "6")}  # head and arm limp
    # The node still on the bus heard the torque-off (idle, zero velocity); the silent one heard nothing.
    assert state["odrive 0"] == {"axis_state": 1, "input_vel": 0.0, "vel": 0.0, "silent": False}
    assert state["odrive 1"]["silent"]
    written = [int(k) for k in re.findall(r"checkpoint written after stage (\d)", err)]
    assert written, "no stage finished before the node fell silent"
    # The health poll stopped it in the stage it fell silent in, not the wheels' next use (stage 5).
    assert "constraint wheel lifted" not in err
    fingerprint = json.loads((run / "config.json").read_text())["fingerprint"]
    ckpt = CheckpointStore(run).load(fingerprint)
    assert ckpt.stage == max(written) - 1 and len(ckpt.results) == max(written)
