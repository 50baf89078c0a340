"""Torque off on every path: a connect that fails or is interrupted while servos are still torqued
from a killed run, the next start after a SIGKILL, a second signal during disable(), and a bus that
refuses a value its register cannot hold."""

from __future__ import annotations

import os
import signal

import pytest

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot, load_config
from backends.emulated.dynamixel import DxlBusEmulator, ServoSpec
from backends.serial import SerialRobot, StaticCameraSource
from backends.serial.dynamixel import tables as ct
from devlearn.app.cli import Terminated
from robot_hal import CommandError, DeviceFaultError, WallClock

TORQUE = ct.BY_NAME["torque_enable"].address


@pytest.fixture
def killed_run(tmp_path):
    """The servo bus as a SIGKILLed run left it: every servo torqued, the wheels turning; and the
    real robot's factory pointed at it (config/emulated.toml read as a robot.toml)."""
    config = load_config(DEFAULT_CONFIG).serial
    with DxlBusEmulator([ServoSpec(s.id, s.model, config.baud_code) for s in config.servos.values()]) as emu:
        now = emu.clock()
        for servo in emu.chain:
            servo.write(TORQUE, b"\x01", now)
        for wheel in (7, 8):
            emu.servo(wheel).write(ct.BY_NAME["operating_mode"].address, bytes([ct.VELOCITY]), now)
        path = tmp_path / "robot.toml"
        path.write_text(DEFAULT_CONFIG.read_text().replace('backend = "emulated"', 'backend = "serial"'))
        clock = WallClock()

        def robot() -> SerialRobot:
            cameras = StaticCameraSource(160, 120, clock)
            return SerialRobot.from_config(path, port=emu.port, clock=clock, cameras=cameras)

        yield emu, robot


def torque(emu) -> dict[int, int]:
    return {i: s["torque_enable"] for i, s in emu.snapshot().items()}


def test_the_next_start_finds_servos_torqued_and_turns_them_off(killed_run, caplog):
    emu, make = killed_run
    assert set(torque(emu).values()) == {1}
    robot = make()
    robot.connect()
    try:
        assert set(torque(emu).values()) == {0}
        assert "torque was still on" in caplog.text
    finally:
        robot.close()


def test_a_connect_that_fails_leaves_every_servo_limp(killed_run):
    emu, make = killed_run
    emu.servo(5).voltage = 6.0  # a supply fault: connect refuses the robot
    robot = make()
    with pytest.raises(DeviceFaultError, match="input voltage 6.0 V"):
        robot.connect()
    assert robot.state == "closed" and set(torque(emu).values()) == {0}


def test_ctrl_c_in_connect_leaves_every_servo_limp(killed_run):
    emu, make = killed_run
    robot = make()
    calls = {"n": 0}
    write = robot.bus.write

    def interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:  # in the middle of the configure, before most servos were set up
            raise KeyboardInterrupt
        return write(*args, **kwargs)

    robot.bus.write = interrupted
    with pytest.raises(KeyboardInterrupt):
        robot.connect()
    assert set(torque(emu).values()) == {0}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_second_signal_during_disable_waits_until_torque_is_off(signum):
    """The CLI's SIGTERM handler raises Terminated, Ctrl-C raises KeyboardInterrupt: either, arriving
    while torque goes off, takes effect only when every servo is limp and the wheels are stopped."""

    def on_sigterm(*_):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        robot = EmulatedRobot.from_config()
        robot.connect()
        robot.enable()
        robot.base.set_velocity({"m1": 2.0, "m2": 2.0})
        write = robot.bus.write
        sent = []

        def signalled(dxl_id, field, value, **kwargs):
            if field == "torque_enable" and value == 0 and not sent:
                sent.append(dxl_id)
                os.kill(os.getpid(), signum)  # delivered now: the handler runs at the next bytecode
            return write(dxl_id, field, value, **kwargs)

        robot.bus.write = signalled
        with pytest.raises(KeyboardInterrupt if signum == signal.SIGINT else Terminated):
            robot.close()
        assert sent and robot.state == "closed"
        snap = robot.emulator.snapshot()
        assert {i: s["torque_enable"] for i, s in snap.items()} == {i: 0 for i in snap}
        assert snap[7]["goal_velocity"] == 0 and snap[8]["goal_velocity"] == 0
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_the_bus_refuses_values_beyond_a_register():
    with EmulatedRobot.from_config() as robot:
        with pytest.raises(CommandError, match=r"velocity_limit = 1000000000000 does not fit its 4-byte register"):
            robot.bus.write(1, "velocity_limit", 10**12)
        with pytest.raises(CommandError, match="goal_pwm = 40000 does not fit its 2-byte register"):
            robot.bus.sync_write("goal_pwm", {1: 40000})
        with pytest.raises(CommandError, match="return_delay_time = -1"):
            robot.bus.write(1, "return_delay_time", -1)
        assert robot.emulator.servo(1).get("velocity_limit") < 1000  # nothing masked was written
    from backends.serial.dynamixel.bus import encode

    assert encode(ct.BY_NAME["goal_position"], -5, "servo 1") == 2**32 - 5  # signed registers take negatives


@pytest.mark.parametrize("interrupted", [2, 7])  # an arm servo (the chain's loop), a wheel (the wheels' loop)
def test_an_interrupt_on_one_servo_still_turns_the_others_off(interrupted, monkeypatch):
    robot = EmulatedRobot.from_config()
    robot.connect()
    robot.enable()
    robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
    real = robot.bus.write

    def write(dxl_id, field, value, **options):
        if (dxl_id, field, value) == (interrupted, "torque_enable", 0):
            raise KeyboardInterrupt  # not a signal, so signals_held cannot defer it
        real(dxl_id, field, value, **options)

    monkeypatch.setattr(robot.bus, "write", write)
    with pytest.raises(KeyboardInterrupt):
        robot.disable()
    monkeypatch.undo()
    try:
        after = torque(robot.emulator)
        assert after.pop(interrupted) == 1
        assert set(after.values()) == {0}
        snap = robot.emulator.snapshot()
        assert snap[7]["goal_velocity"] == 0 and snap[8]["goal_velocity"] == 0
    finally:
        robot.close()


def test_an_interrupt_in_one_sim_part_still_turns_the_others_off():
    """SimRobot._disable on stand-ins: a KeyboardInterrupt in the head's torque off skips neither arm nor wheels."""
    from types import SimpleNamespace

    from backends.sim import SimRobot

    limp = []

    def part(name, fails=False):
        def torque_off():
            if fails:
                raise KeyboardInterrupt
            limp.append(name)
        return SimpleNamespace(torque_off=torque_off)

    robot = SimpleNamespace(world=SimpleNamespace(connected=True), head=part("head", fails=True),
                            arm=part("arm"), base=part("base"))
    with pytest.raises(KeyboardInterrupt):
        SimRobot._disable(robot)
    assert limp == ["arm", "base"]
