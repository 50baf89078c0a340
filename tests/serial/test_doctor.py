"""``devlearn doctor`` and ``diagnose`` against the emulator: healthy, and with classic bring-up mistakes."""

from __future__ import annotations

import re
from typing import Any

import pytest

from backends.emulated import DEFAULT_CONFIG, load_config
from backends.emulated.doctor import diagnose as diagnose_emulated
from backends.emulated.dynamixel import DxlBusEmulator, ServoSpec
from backends.serial.doctor import diagnose, latency_timers
from devlearn.app.cli import main


def config_servos(baud_code: int = 3, skip: tuple[int, ...] = ()) -> list[ServoSpec]:
    config = load_config(DEFAULT_CONFIG).serial
    return [ServoSpec(s.id, s.model, baud_code) for s in config.servos.values() if s.id not in skip]


def driver_config(tmp_path):
    """config/emulated.toml as the real robot's driver reads it: the same servos, any port."""
    path = tmp_path / "robot.toml"
    path.write_text(DEFAULT_CONFIG.read_text().replace('backend = "emulated"', 'backend = "serial"'))
    return path


def test_cli_doctor_against_the_emulator_lists_every_servo(capsys):
    assert main(["doctor", "--backend", "emulated"]) == 0
    out = capsys.readouterr().out
    for joint in ("shoulder", "elbow", "wrist", "gripper", "pan", "tilt", "m1", "m2"):
        assert joint in out
    assert "XM430-W350" in out and "XL430-W250" in out and "8/8 servos answer" in out


def test_doctor_of_the_real_robot_needs_its_config(capsys):
    assert main(["doctor"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--config config/robot.toml" in err and "--backend emulated" in err and "\n" not in err


def test_healthy_report_has_model_firmware_voltage_temperature():
    report = diagnose_emulated()
    assert report.ok and report.emulated and len(report.servos) == 8
    pan = next(s for s in report.servos if s.joint == "pan")
    assert (pan.id, pan.model, pan.firmware, pan.voltage, pan.temperature, pan.hardware_error) == (
        5,
        1060,
        46,
        12.0,
        32,
        0,
    )


def test_wrong_baud_rate_is_found_by_scanning():
    with DxlBusEmulator(config_servos(baud_code=1)) as emu:
        report = diagnose(DEFAULT_CONFIG, port=emu.port)
    assert not report.ok and not any(s.found for s in report.servos)
    assert any("answer at 57600 bit/s" in h and "baud_rate = 57600" in h for h in report.hints), report.hints


def test_missing_id_and_a_servo_with_the_wrong_id():
    servos = config_servos(skip=(8,)) + [ServoSpec(9, 1060)]
    with DxlBusEmulator(servos) as emu:
        report = diagnose(DEFAULT_CONFIG, port=emu.port, scan_bauds=False)
    m2 = next(s for s in report.servos if s.joint == "m2")
    assert not m2.found and not report.ok
    assert any(
        "id 9 (XL430-W250) answers but is not in the config" in h and "8 (m2)" in h for h in report.hints
    )


def test_duplicate_id_is_diagnosed_from_garbled_replies():
    servos = config_servos() + [ServoSpec(2, 1020)]
    with DxlBusEmulator(servos) as emu:
        report = diagnose(DEFAULT_CONFIG, port=emu.port, scan_bauds=False)
    elbow = next(s for s in report.servos if s.joint == "elbow")
    assert elbow.problem == "garbled answers"
    assert any("share this id" in h and "2 (elbow)" in h for h in report.hints)


def test_hardware_error_and_low_supply_are_reported():
    with DxlBusEmulator(config_servos()) as emu:
        emu.set_hardware_error(3, 0x01)
        emu.servo(4).voltage = 9.0
        report = diagnose(DEFAULT_CONFIG, port=emu.port)
    by_joint = {s.joint: s for s in report.servos}
    assert "input voltage error" in by_joint["wrist"].problem
    assert "9.0 V" in by_joint["gripper"].problem
    assert any("reboot" in h for h in report.hints)


def test_latency_timer_hint(tmp_path):
    device = tmp_path / "bus" / "usb-serial" / "devices" / "ttyUSB0"
    device.mkdir(parents=True)
    (device / "latency_timer").write_text("16\n")
    assert latency_timers(tmp_path) == {"ttyUSB0": 16}
    with DxlBusEmulator(config_servos()) as emu:
        report = diagnose(DEFAULT_CONFIG, port=emu.port, sysfs=tmp_path)
    assert any("latency timer is 16 ms" in h and "ttyUSB0/latency_timer" in h for h in report.hints)


@pytest.mark.parametrize("port", ["/dev/ttyUSB-devlearn-missing"])
def test_missing_port(port):
    report = diagnose(DEFAULT_CONFIG, port=port)
    assert not report.ok and not report.port_opened
    assert any("no such device" in h for h in report.hints), report.hints


def test_a_second_program_on_the_bus_is_refused_and_diagnosed(tmp_path):
    from backends.serial import SerialRobot
    from robot_hal import HalConnectionError

    with DxlBusEmulator(config_servos()) as emu:
        first = SerialRobot.from_config(driver_config(tmp_path), port=emu.port)
        second = SerialRobot.from_config(driver_config(tmp_path), port=emu.port)
        with first:
            with pytest.raises(HalConnectionError, match="port busy"):
                second.connect()
            report = diagnose(DEFAULT_CONFIG, port=emu.port)
            assert not report.port_opened and any("port busy" in h for h in report.hints)
            first.arm.read()  # undisturbed


def test_port_problems_are_actionable():
    import errno

    import serial

    from backends.serial.dynamixel.bus import _port_problem

    denied = serial.SerialException(errno.EACCES, "could not open port /dev/ttyUSB0: Permission denied")
    assert "dialout" in _port_problem(denied)
    busy = serial.SerialException(errno.EBUSY, "could not open port /dev/ttyUSB0: Device or resource busy")
    assert "port busy" in _port_problem(busy)


def odrive_config(tmp_path, channel: str):
    """config/emulated.toml with the wheels moved to ODrive nodes 0 and 1 on a virtual CAN channel."""
    text = DEFAULT_CONFIG.read_text().replace('wheels = "dynamixel"', 'wheels = "odrive"')
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("m1 = {", "m2 = {")))
    text += (f'\n[can]\ninterface = "virtual"\nchannel = "{channel}"\nbitrate = 250000\n'
             "[can.motors.m1]\nnode_id = 0\ndirection = 1\n[can.motors.m2]\nnode_id = 1\ndirection = -1\n")
    path = tmp_path / "odrive.toml"
    path.write_text(text)
    return path


def test_doctor_includes_can_nodes_through_the_odrive_driver(tmp_path, monkeypatch):
    """The seam, with a test double standing in for backends.serial.odrive."""
    import sys
    import types
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class FakeCanConfig:
        interface: str = "socketcan"
        channel: str = "can0"
        bitrate: int = 250000
        motors: dict[str, Any] | None = None

    @dataclass(frozen=True)
    class FakeNode:
        node_id: int
        wheel: str | None
        ok: bool
        heartbeat_seen: bool = True
        axis_state_name: str = "idle"
        axis_error_text: str = "0x0 (none)"
        heartbeat_age_s: float | None = 0.01
        encoder_pos: float | None = 0.0
        encoder_vel: float | None = 0.0

    def probe_nodes(config, listen_s=None):
        return [FakeNode(0, "m1", True), FakeNode(1, "m2", False, heartbeat_seen=False, heartbeat_age_s=None)]

    class NoNodes:  # the emulated ODrive nodes need the real backends.serial.odrive
        def __enter__(self): return self
        def __exit__(self, *exc): ...

    from backends.emulated.odrive import wiring as can_nodes

    monkeypatch.setattr(can_nodes, "emulated_nodes", lambda *args: NoNodes())
    fake = types.ModuleType("backends.serial.odrive")
    fake.CanConfig, fake.probe_nodes = FakeCanConfig, probe_nodes
    def hints(statuses, config):
        return [f"node {n.node_id} ({n.wheel}) is silent" for n in statuses if not n.ok]

    fake.hints = hints
    fake.OdriveWheelBase = lambda config, specs, clock, lifecycle, counters, deadman_s: None
    monkeypatch.setitem(sys.modules, "backends.serial.odrive", fake)
    import backends.serial

    monkeypatch.setattr(backends.serial, "odrive", fake, raising=False)  # `from backends.serial import odrive`
    report = diagnose_emulated(odrive_config(tmp_path, "unused"))
    assert report.can_checked and [n.node_id for n in report.can_nodes] == [0, 1]
    assert len(report.servos) == 6 and all(s.found for s in report.servos)
    assert not report.ok and "node 1 (m2) is silent" in report.hints


def test_doctor_against_both_emulators(tmp_path, capsys):
    """wheels = "odrive": the emulated backend's doctor emulates the ODrive nodes beside the servos."""
    path = odrive_config(tmp_path, f"doctor-{id(tmp_path)}")
    assert main(["doctor", "--backend", "emulated", "--config", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ODrive nodes on CAN" in out and "6/6 servos answer" in out
    assert re.findall(r"(\d)\s+│ (m\d)\s+│ idle", out) == [("0", "m1"), ("1", "m2")]


def test_emulator_in_its_own_process_serves_doctor_and_robot(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from backends.serial import SerialRobot

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen([sys.executable, "-m", "backends.emulated"], cwd=root, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = proc.stdout.readline().split()
        assert line[0] == "port", line
        report = diagnose(DEFAULT_CONFIG, port=line[1], scan_bauds=False)
        assert report.ok and len(report.servos) == 8
        with SerialRobot.from_config(driver_config(tmp_path), port=line[1]) as robot:
            assert robot.arm.move({"elbow": 0.5}, timeout=2.0).reached
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
