"""The whole curriculum through the real serial drivers against the emulated servos and the digital
twin (``--backend emulated``, config/emulated.toml), at run level: the run folder, 1 % corrupted
status packets retried and counted, a servo unplugged mid-run, faults mid-run (supply sag,
overload, over-temperature, a frozen camera), SIGTERM mid-run. Each run is a
``devlearn`` process; the emulator writes its servos' final state (after the backend's torque-off)
to a file the tests read."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from backends.emulated import DEFAULT_CONFIG
from backends.emulated.config import write_variant

PROFILE = str(Path(__file__).with_name("tiny_emulated.toml"))
# Wall-time guards against a hang, not timing targets: emulated time does not race the wall, so a
# busy machine (benchmarks/load_test.sh) makes a run slower, never different; these allow for that.
RUN_S = 900
STAGES = ["visual_resolution", "eye_joint", "shoulder_elbow", "wrist_gripper", "wheel"]
WHEEL_IDS = ("7", "8")
# Emulated seconds into the tiny profile (seed 0; emulated time does not depend on the host): fixation
# is checkpointed at 1 s, saccades are learned until 17 s, then the shoulder and elbow until 22 s.
SACCADES_AT_S = 5.0
FAULT_AT_S = 18.0


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


def emulated_config(tmp: Path, **emulator: str) -> tuple[Path, Path]:
    """config/emulated.toml with lines of [emulator] and its faults set; (config, final-state file)."""
    return write_variant(tmp, DEFAULT_CONFIG, **emulator)


def start(config: Path, out: Path, profile: str = PROFILE) -> subprocess.Popen:
    return subprocess.Popen(cli("--backend", "emulated", "--config", str(config), "--profile", profile,
                                "--out", str(out), "--rerun", "off"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def assert_safe(final: Path) -> dict:
    """Every emulated servo with torque off, both wheels commanded to and turning at zero."""
    state = json.loads(final.read_text())
    assert len(state) == 8
    assert {i: s["torque_enable"] for i, s in state.items()} == {i: 0 for i in state}
    for wheel in WHEEL_IDS:
        assert state[wheel]["goal_velocity"] == 0 and state[wheel]["present_velocity"] == 0
    return state


@pytest.fixture(scope="module")
def faulty_run(tmp_path_factory):
    """The tiny profile with 1 % of the servos' status packets corrupted, to the end."""
    tmp = tmp_path_factory.mktemp("faulty")
    config, final = emulated_config(tmp, corrupt_packet_rate="0.01")
    t0 = time.monotonic()
    proc = start(config, tmp / "run")
    out, err = proc.communicate(timeout=RUN_S)
    return {"dir": tmp / "run", "rc": proc.returncode, "out": out, "err": err, "final": final,
            "wall_s": time.monotonic() - t0}


def test_the_emulated_run_completes(faulty_run):
    # Its wall time is printed, not asserted: this machine is shared, and timings belong in benchmarks.
    assert faulty_run["rc"] == 0, faulty_run["err"][-3000:]
    print(f"emulated tiny run: {faulty_run['wall_s']:.1f} s wall")


def test_the_run_folder_is_the_same_as_the_sims(faulty_run):
    run = faulty_run["dir"]
    report = json.loads((run / "report.json").read_text())
    assert report["backend"] == "emulated"
    assert [s["constraint"] for s in report["stages"]] == STAGES
    phi = json.loads((run / "config.json").read_text())["learner"]["lcas"]["phi"]
    for stage in report["stages"]:
        assert stage["epochs"] >= 1 and stage["samples"] >= 1
        assert stage["G"][0] > phi, f"{stage['constraint']} started below phi: learned nothing"
    # Fixation and saccade saturate on the emulated robot too: the twin's images are a real scene.
    assert report["stages"][0]["saturated"] and report["stages"][1]["saturated"]
    for net in report["networks"].values():
        assert 0 <= net["test_error"] < 1
    assert {k: v["trials"] for k, v in report["evaluation"].items()} == {"near_body": 1, "mobile": 1}
    for rel in ("checkpoint.json", "networks/R1.npz", "networks/R2.npz", "pools/near_body.npz",
                "pools/mobile.npz", "figures/training_curves.png", "figures/test_errors.png"):
        assert (run / rel).is_file(), rel


def test_corrupted_status_packets_are_retried_and_counted_in_the_report(faulty_run):
    report = json.loads((faulty_run["dir"] / "report.json").read_text())
    devices = report["devices"]
    packets = devices["emulator"]["status_packets"]
    retries = devices["bus"]["retries"]
    print(f"retries: {retries} for {packets} status packets")
    assert retries == report["safety"]["retries"]
    # About one retry per hundred status packets (a sync read is retried whole for one bad reply).
    assert 0.004 * packets < retries < 0.03 * packets, (retries, packets)
    assert devices["bus"]["lost_servos"] == []
    assert devices["twin"]["servo_blocks"] > 0  # toys were held: the physics stopped the gripper
    assert_safe(faulty_run["final"])


def assert_checkpoint_kept(run: Path, err: str) -> None:
    """The stages that finished before the fault are the run's checkpoint, whole."""
    from devlearn.runs.checkpoint import CheckpointStore

    written = [int(k) for k in re.findall(r"checkpoint written after stage (\d)", err)]
    assert written, "no stage finished before the fault"
    fingerprint = json.loads((run / "config.json").read_text())["fingerprint"]
    ckpt = CheckpointStore(run).load(fingerprint)
    assert ckpt.stage == max(written) - 1 and len(ckpt.results) == max(written)


def test_a_servo_unplugged_mid_run_ends_it_with_one_line_and_the_checkpoint_intact(tmp_path):
    # While the shoulder and elbow learn, fixation and saccade checkpointed (see FAULT_AT_S).
    config, final = emulated_config(tmp_path, unplug_id="2", unplug_after_s=str(FAULT_AT_S))
    proc = start(config, tmp_path / "run")
    _, err = proc.communicate(timeout=RUN_S)
    assert proc.returncode == 1, err[-3000:]
    last = err.strip().splitlines()[-1]
    assert re.search(r"servo 2 \(elbow\)", last), last
    assert "Traceback" not in err
    state = assert_safe_except(final, "2")
    assert state["2"]["torque_enable"] == 1  # unplugged: it never heard the torque-off
    assert_checkpoint_kept(tmp_path / "run", err)


# Faults scheduled in [[emulator.faults.events]], and the one line a user gets: what happened, to
# which servo or camera, what to check. The servo faults strike while the arm moves, the frozen
# camera while the head makes saccades, each as early as a finished stage allows (a run costs CPU).
FAULTS = {
    "supply_sag": ({"kind": "supply_sag", "after_s": FAULT_AT_S, "value": 8.0},
                   r"servo \d \(\w+\): hardware error status 0x01: input voltage error: check the supply"),
    "overload": ({"kind": "overload", "after_s": FAULT_AT_S, "id": 1},
                 r"servo 1 \(shoulder\): hardware error status 0x20: overload: free the joint .*reboot the servo"),
    "overheat": ({"kind": "overheat", "after_s": FAULT_AT_S, "id": 2, "value": 75.0},
                 r"servo 2 \(elbow\): temperature 75 C above 70 C during the run: let it cool down"),
    "frozen_camera": ({"kind": "frozen_camera", "after_s": SACCADES_AT_S},
                      r"left and right cameras \(the digital twin's render\): the same frame 5 times while the "
                      r"head turned \d+\.\d\d rad: frozen \(check the cable"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_fault_mid_run_ends_it_with_one_line_torque_off_and_the_checkpoint_kept(fault, tmp_path):
    """A supply sag (every servo's alert bit), an overload, an over-temperature (the health poll
    against [serial] max_temperature), a frozen camera: the run stops with one line (exit 1), every
    servo goes limp and the wheels stop on the way out, the finished stages stay checkpointed."""
    event, message = FAULTS[fault]
    config, final = emulated_config(tmp_path)
    table = "".join(f"{k} = {json.dumps(v)}\n" for k, v in event.items())
    config.write_text(config.read_text() + f"\n[[emulator.faults.events]]\n{table}")
    proc = start(config, tmp_path / "run")
    _, err = proc.communicate(timeout=RUN_S)
    assert proc.returncode == 1, err[-3000:]
    last = err.strip().splitlines()[-1]
    assert re.fullmatch(r"devlearn: DeviceFaultError: " + message + ".*", last), last
    assert "Traceback" not in err
    assert_safe(final)
    assert_checkpoint_kept(tmp_path / "run", err)


def assert_safe_except(final: Path, lost: str) -> dict:
    state = json.loads(final.read_text())
    others = {i: s["torque_enable"] for i, s in state.items() if i != lost}
    assert others == {i: 0 for i in others}
    for wheel in WHEEL_IDS:
        assert state[wheel]["present_velocity"] == 0
    return state


def test_sigterm_mid_run_leaves_every_servo_limp_and_the_wheels_stopped(tmp_path):
    """Terminated during mobile learning, whose random walks keep the wheels turning."""
    config, final = emulated_config(tmp_path)
    # The fewest reach samples the profile allows, so the run gets to the wheels quickly.
    profile = Path(PROFILE).read_text()
    profile = re.sub(r"(?m)^train_samples = .*$", "train_samples = 4", profile)
    profile = re.sub(r"(?m)^test_samples = .*$", "test_samples = 2", profile)
    profile = re.sub(r"(?m)^centres = 6$", "centres = 4", profile)
    (tmp_path / "fast.toml").write_text(profile)
    out = tmp_path / "run"
    proc = start(config, out, str(tmp_path / "fast.toml"))
    manifest = out / "checkpoint.json"
    deadline = time.monotonic() + RUN_S
    while not (manifest.exists() and json.loads(manifest.read_text())["stage"] >= 3):
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        assert time.monotonic() < deadline, "stage 4 did not finish in time"
        time.sleep(0.2)
    time.sleep(2.0)  # inside the mobile stage: random walks of the wheels
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=RUN_S)
    assert proc.returncode == 143, err[-3000:]
    assert "terminated; robot stopped and disabled" in err.strip().splitlines()[-1]
    assert "constraint wheel lifted" in err
    assert_safe(final)
