"""The serial driver against the in-process emulator (the emulated backend, config/emulated.toml):
conformance, cycles, faults, exits; and the real robot's factory."""

from __future__ import annotations

import dataclasses
import json

import pytest

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot, load_config
from backends.emulated.dynamixel import Faults
from backends.serial import SerialRobot
from robot_hal import (
    ConfigError,
    DeviceFaultError,
    HalConnectionError,
    ManualClock,
    check_robot,
    create_robot,
)


class Terminated(BaseException):
    """What the CLI raises on SIGTERM."""


def make_robot(clock=None, **serial_changes) -> EmulatedRobot:
    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    if serial_changes:
        config = dataclasses.replace(config, **serial_changes)
    return EmulatedRobot(description, config, emulator, can_table=loaded.can_table, clock=clock)


def torque(robot: EmulatedRobot) -> dict[int, int]:
    """After close(): every servo's torque enable as the emulator has it."""
    return {i: s["torque_enable"] for i, s in robot.emulator.snapshot().items()}


def test_registry_builds_it_and_check_robot_passes():
    robot = create_robot("emulated")
    assert isinstance(robot, EmulatedRobot) and isinstance(robot, SerialRobot)
    with robot:
        report = check_robot(robot)
        assert report.ok, report.failures
    assert set(torque(robot).values()) == {0}
    assert robot.emulator.port and robot.state == "closed" and robot.emulator.error is None


def test_one_sync_read_and_one_sync_write_per_cycle():
    # The robot's clock decides how old a cached read is: a manual one makes the counts exact.
    with make_robot(clock=ManualClock(), health_period_s=0.0) as robot:  # no health poll in the counts
        stats = robot.emulator.stats
        reads, writes, packets = robot.chain.reads, robot.chain.writes, stats.instructions
        with robot.control_cycle():
            robot.head.command({"pan": 0.1, "tilt": -0.1})
            robot.arm.command({"shoulder": 0.1, "elbow": 0.2})
            robot.arm.tactile()
        assert (robot.chain.reads - reads, robot.chain.writes - writes) == (1, 1)
        robot.bus.packets.ping(robot.bus.port, 1)  # a round trip: the (unanswered) sync write was handled
        assert stats.instructions - packets == 3
        goals = {i: s["goal_position"] for i, s in robot.emulator.snapshot().items()}
        cal = robot.calibration
        assert goals[cal["pan"].id] == cal["pan"].to_ticks(0.1)
        assert goals[cal["elbow"].id] == cal["elbow"].to_ticks(0.2)
        # Outside a cycle the HAL reads before it commands; the cached read makes that one read.
        robot.clock.sleep(0.01)
        reads, writes = robot.chain.reads, robot.chain.writes
        robot.head.read()
        robot.head.command({"pan": 0.0})
        robot.arm.command({"elbow": 0.0})
        assert (robot.chain.reads - reads, robot.chain.writes - writes) == (1, 2)
        robot.clock.sleep(0.01)  # older than read_cache_s: the next read is fresh
        robot.head.read()
        assert robot.chain.reads - reads == 2


def test_corrupted_status_packets_are_retried_and_counted():
    with make_robot() as robot:
        robot.emulator.faults = Faults(corrupt_packet_rate=0.01, seed=3)
        for i in range(120):
            with robot.control_cycle():
                robot.arm.command({"shoulder": 0.2 * (i % 2)})
                robot.head.read()
        assert robot.counters.retries > 0
        assert robot.emulator.stats.status_packets > 700


def test_unplugged_servo_mid_run_names_it_and_the_others_go_limp():
    robot = make_robot()
    with pytest.raises(HalConnectionError, match=r"servo 2 \(elbow\)"):
        with robot:
            robot.arm.command({"elbow": 0.2})
            robot.clock.sleep(0.01)
            robot.emulator.unplug(2)
            for _ in range(5):
                robot.clock.sleep(0.01)
                robot.arm.read()
    after = torque(robot)
    assert after.pop(2) == 1  # it never heard the torque-off
    assert set(after.values()) == {0}
    assert robot.counters.retries >= robot.config.retries


def test_hardware_error_names_id_joint_and_meaning():
    robot = make_robot()
    with pytest.raises(DeviceFaultError) as info:
        with robot:
            robot.arm.read()
            robot.emulator.set_hardware_error(3, 0x24)
            robot.clock.sleep(0.01)
            robot.arm.read()
    assert info.value.device == "servo 3 (wrist)"
    assert "overheating" in info.value.detail and "overload" in info.value.detail
    assert set(torque(robot).values()) == {0}


def test_terminate_inside_with_leaves_torque_off_and_wheels_stopped():
    robot = make_robot()
    with pytest.raises(Terminated):
        with robot:
            robot.base.set_velocity({"m1": 2.0, "m2": -2.0})
            robot.arm.command({"shoulder": 0.3})
            robot.clock.sleep(0.05)
            assert robot.emulator.snapshot()[7]["present_velocity"] != 0
            raise Terminated()
    snap = robot.emulator.snapshot()
    assert {s["torque_enable"] for s in snap.values()} == {0}
    for wheel in (7, 8):
        assert snap[wheel]["goal_velocity"] == 0 and snap[wheel]["present_velocity"] == 0


def test_eeprom_write_refused_while_torque_on():
    with make_robot() as robot:
        with pytest.raises(DeviceFaultError, match="access error"):
            robot.bus.write(1, "operating_mode", 1)
        assert robot.emulator.servo(1).mode == 3


def test_gripper_touch_from_present_current():
    """The twin's caretaker puts a ball in; the gripper servo stalls on it and its current says touch."""
    with make_robot() as robot:
        assert robot.arm.read()["gripper"] == pytest.approx(1.0, abs=0.01)  # powered on open
        assert not robot.arm.tactile().contact
        robot.playground.place_in_gripper()
        result = robot.arm.move({"gripper": 0.0}, timeout=2.0)
        assert not result.reached and 0.45 < result.positions["gripper"] < 0.65  # a 5 cm ball
        reading = robot.arm.tactile()
        assert reading.contact and reading.force > 0.3  # amperes
        robot.playground.remove_toys()
        robot.arm.move({"gripper": 1.0}, timeout=2.0)
        assert not robot.arm.tactile().contact


def test_wheel_drive_odometry():
    with make_robot() as robot:
        result = robot.base.drive({"m1": 1.5, "m2": -1.0}, timeout=3.0)
        assert result.reached
        assert result.positions["m1"] == pytest.approx(1.5, abs=0.05)
        assert result.positions["m2"] == pytest.approx(-1.0, abs=0.05)


def test_calibration_file_sign_and_zero(tmp_path):
    cal = tmp_path / "servos.json"
    cal.write_text(json.dumps({"pan": {"id": 5, "sign": -1, "zero_ticks": 2100}}))
    with make_robot(calibration=cal) as robot:
        pan = robot.calibration["pan"]
        assert (pan.sign, pan.zero_ticks) == (-1, 2100)
        robot.head.move({"pan": 0.3}, timeout=2.0)
        ticks = robot.emulator.snapshot()[5]["present_position"]
        assert ticks == pytest.approx(2100 - 0.3 / (2 * 3.141592653589793 / 4096), abs=8)
        assert robot.head.read()["pan"] == pytest.approx(0.3, abs=0.01)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"pan": {"id": 9}}))
    with pytest.raises(ConfigError, match="pan.id"):
        make_robot(calibration=bad)


def test_connect_checks_model_voltage_and_presence():
    robot = make_robot()
    robot.emulator.servo(5).store("model_number", 1020)
    with pytest.raises(ConfigError, match=r"servo 5 \(pan\): is a XM430-W350"):
        robot.connect()
    assert robot.state == "closed" and not robot.bus.is_open

    robot = make_robot()
    robot.emulator.servo(6).voltage = 9.1
    with pytest.raises(DeviceFaultError, match=r"servo 6 \(tilt\).*9.1 V"):
        robot.connect()

    robot = make_robot()
    robot.emulator.unplug(8)
    with pytest.raises(HalConnectionError, match=r"no answer from servo 8 \(m2\)"):
        robot.connect()


def test_wheel_bus_watchdog_is_the_backstop_and_is_re_armed():
    with make_robot() as robot:
        robot.base.set_velocity({"m1": 2.0, "m2": 2.0})
        robot.clock.sleep(0.45)  # the host is silent: no HAL deadman runs, the servos' watchdog does
        snap = robot.emulator.snapshot()
        assert snap[7]["present_velocity"] == 0 and snap[7]["bus_watchdog"] == 0xFF
        robot.base.set_velocity({"m1": 2.0, "m2": 2.0})  # re-arms, then moves again
        robot.clock.sleep(0.05)
        odo = robot.base.odometry()
        assert odo.velocities["m1"] == pytest.approx(2.0, abs=0.05)
        robot.base.stop()


def test_real_sigterm_through_the_cli_handler_leaves_the_robot_safe():
    import signal

    from devlearn.app import cli

    robot = make_robot()
    previous = signal.signal(signal.SIGTERM, cli._on_sigterm)
    try:
        with pytest.raises(cli.Terminated):
            with robot:
                robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
                signal.raise_signal(signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, previous)
    snap = robot.emulator.snapshot()
    assert {s["torque_enable"] for s in snap.values()} == {0}
    assert snap[7]["goal_velocity"] == snap[8]["goal_velocity"] == 0


def test_the_physical_template_drives_an_external_emulator():
    """config/robot.example.toml as written for hardware, with only the port pointed at an emulator."""
    from backends.emulated.dynamixel import DxlBusEmulator, ServoSpec
    from backends.serial import StaticCameraSource
    from backends.serial import load_config as load_real
    from robot_hal import WallClock

    example = DEFAULT_CONFIG.parent / "robot.example.toml"
    config = load_real(example).serial
    assert config.port == "/dev/ttyUSB0" and config.cameras.kind == "opencv"
    servos = [ServoSpec(s.id, s.model, config.baud_code) for s in config.servos.values()]
    with DxlBusEmulator(servos) as emu:
        clock = WallClock()
        robot = SerialRobot.from_config(example, port=emu.port, clock=clock,
                                        cameras=StaticCameraSource(320, 240, clock))
        assert not hasattr(robot, "emulator") and robot.oracle is None
        with robot:
            report = check_robot(robot)
            assert report.ok, report.failures
        assert {s["torque_enable"] for s in emu.snapshot().values()} == {0}


def test_toml_calibration_file(tmp_path):
    cal = tmp_path / "servos.toml"
    cal.write_text("[elbow]\nid = 2\nzero_ticks = 1900\nmin_ticks = 1000\nmax_ticks = 3500\n")
    robot = make_robot(calibration=cal)
    elbow = robot.calibration["elbow"]
    assert (elbow.zero_ticks, elbow.min_ticks, elbow.max_ticks) == (1900, 1000, 3500)
    # Joints the file leaves out keep the defaults, with servo limits just outside the joint limits.
    shoulder = robot.calibration["shoulder"]
    lower = robot.description.arm["shoulder"].lower
    assert shoulder.zero_ticks == 2048 and shoulder.min_ticks == shoulder.to_ticks(lower - 0.05)


def test_odrive_wheels_come_from_the_odrive_driver(monkeypatch):
    """wheels = "odrive" imports backends.serial.odrive lazily and builds its OdriveWheelBase from [can]."""
    import sys
    import types
    from dataclasses import dataclass

    from robot_hal import WheelBase, WheelOdometry

    @dataclass(frozen=True)
    class FakeCanConfig:
        channel: str = "can0"

    class FakeOdriveWheelBase(WheelBase):
        """Test double standing in for the CAN helper's class: records lifecycle calls."""

        def __init__(self, config, specs, clock, lifecycle, counters, deadman_s):
            super().__init__(specs, clock, lifecycle, counters, deadman_s)
            self.config, self.calls, self.sent = config, [], []

        def connect(self):
            self.calls.append("connect")

        def enable(self):
            self.calls.append("enable")

        def disable(self):
            self.calls.append("disable")

        def close(self):
            self.calls.append("close")

        def _write_velocities(self, velocities):
            self.sent.append(dict(velocities))

        def _read_odometry(self):
            return WheelOdometry({"m1": 0.0, "m2": 0.0}, {"m1": 0.0, "m2": 0.0}, self.clock.now())

    class NoNodes:
        """The emulated ODrive nodes need the real backends.serial.odrive; the fake wheel base needs none."""

        def start(self): ...
        def stop(self): ...

    from backends.emulated.odrive import wiring as can_nodes

    fake = types.ModuleType("backends.serial.odrive")
    fake.CanConfig, fake.OdriveWheelBase = FakeCanConfig, FakeOdriveWheelBase
    monkeypatch.setitem(sys.modules, "backends.serial.odrive", fake)
    import backends.serial

    monkeypatch.setattr(backends.serial, "odrive", fake, raising=False)  # `from backends.serial import odrive`
    monkeypatch.setattr(can_nodes, "emulated_nodes", lambda *args: NoNodes())
    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    servos = {n: s for n, s in config.servos.items() if n not in ("m1", "m2")}
    config = dataclasses.replace(config, wheels="odrive", servos=servos)
    with pytest.raises(ConfigError, match="can: missing table"):
        EmulatedRobot(description, config, emulator)
    robot = EmulatedRobot(description, config, emulator, can_table={"channel": "vcan9"})
    assert isinstance(robot.base, FakeOdriveWheelBase) and robot.base.config.channel == "vcan9"
    assert "m1" not in robot.calibration
    with robot:
        robot.base.set_velocity({"m1": 1.0})
    assert robot.base.calls == ["connect", "enable", "disable", "close"]
    assert robot.base.sent[-1] == {"m1": 0.0, "m2": 0.0}


def test_terminate_in_the_middle_of_a_transaction_still_turns_torque_off(monkeypatch):
    """A signal lands while the SDK waits for a status packet: its port-in-use flag stays set and
    late bytes are still coming; the way out must still reach every servo."""
    robot = make_robot()
    with pytest.raises(Terminated):
        with robot:
            robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
            real = robot.bus.packets.readRx

            def interrupted(port, dxl_id, length):
                monkeypatch.setattr(robot.bus.packets, "readRx", real)
                raise Terminated()

            monkeypatch.setattr(robot.bus.packets, "readRx", interrupted)
            robot.clock.sleep(0.01)
            robot.arm.read()
    snap = robot.emulator.snapshot()
    assert {s["torque_enable"] for s in snap.values()} == {0}
    assert snap[7]["present_velocity"] == 0


def test_connect_writes_the_eeprom_setup_with_torque_off():
    robot = make_robot()
    robot.emulator.servo(6).temperature = 80
    with pytest.raises(DeviceFaultError, match=r"servo 6 \(tilt\): temperature 80 C"):
        robot.connect()
    robot = make_robot()
    robot.connect()
    try:
        for name, cal in robot.calibration.items():
            servo = robot.emulator.servo(cal.id)
            assert servo.get("return_delay_time") == 0 and not servo.torque_enabled
            if name in ("m1", "m2"):
                assert servo.mode == 1 and servo.get("velocity_limit") >= 209  # 5 rad/s = 208.5 units
            else:
                assert servo.mode == 3
                assert (servo.get("min_position_limit"), servo.get("max_position_limit")) == \
                    (cal.min_ticks, cal.max_ticks)
                assert servo.get("profile_velocity") > 0 and servo.get("bus_watchdog") == 0
        robot.enable()
        assert robot.emulator.servo(7).get("bus_watchdog") == 15  # 0.3 s in 20 ms units
    finally:
        robot.close()


def odrive_robot(clock: str = "host", time_scale: float = 1.0, events=()) -> EmulatedRobot:
    """Servos on the emulated Dynamixel bus, wheels on the ODrive nodes the robot emulates on CAN."""
    from backends.emulated.config import FaultEvent

    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    servos = {n: s for n, s in config.servos.items() if n not in ("m1", "m2")}
    faults = dataclasses.replace(emulator.faults, events=tuple(FaultEvent(**e) for e in events))
    emulator = dataclasses.replace(emulator, clock=clock, time_scale=time_scale, faults=faults)
    config = dataclasses.replace(config, wheels="odrive", servos=servos)
    can_table = {"interface": "virtual", "channel": f"serial-odrive-{id(config)}", "bitrate": 250000,
                 "motors": {"m1": {"node_id": 0, "direction": 1}, "m2": {"node_id": 1, "direction": -1}}}
    return EmulatedRobot(description, config, emulator, can_table=can_table)


@pytest.mark.parametrize("clock", ["host", "wall"])
def test_odrive_wheels_on_the_emulated_can_nodes_pass_check_robot(clock):
    from backends.serial.odrive import OdriveWheelBase

    robot = odrive_robot(clock)
    assert isinstance(robot.base, OdriveWheelBase)
    with robot:
        report = check_robot(robot)
        assert report.ok, report.failures
    assert {robot.can_nodes.node(n).axis_state for n in (0, 1)} == {1}  # idle again, heard before the nodes stopped


def test_a_can_node_silent_mid_run_is_a_health_fault_naming_it():
    """A scheduled can_silent: the wheels are not in use, yet the next health poll stops the run."""
    robot = odrive_robot(events=[{"kind": "can_silent", "after_s": 0.5, "id": 1}])
    with pytest.raises(DeviceFaultError, match=r"^ODrive node 1 \(m2\): silent: no heartbeat .* check its power"):
        with robot:
            for _ in range(100):
                robot.arm.move({"elbow": -0.2}, timeout=1.0)
                robot.arm.move({"elbow": -0.4}, timeout=1.0)
    assert robot.clock.now() < 0.5 + 0.3 + robot.config.health_period_s + 1.0
    assert {s["torque_enable"] for s in robot.emulator.snapshot().values()} == {0}
    assert robot.can_nodes.node(0).axis_state == 1 and robot.can_nodes.node(1).silent


def test_odrive_wheels_on_the_scaled_wall_clock_are_refused():
    with pytest.raises(ConfigError, match="time_scale: ODrive wheels on the wall clock"):
        odrive_robot("wall", time_scale=10.0)
    with pytest.raises(ConfigError, match="no ODrive node 5"):
        odrive_robot(events=[{"kind": "can_silent", "after_s": 1.0, "id": 5}])


def test_a_cycle_that_raised_sends_no_goals():
    with make_robot() as robot:
        writes = robot.chain.writes
        with pytest.raises(RuntimeError):
            with robot.control_cycle():
                robot.arm.command({"shoulder": 0.3})
                raise RuntimeError("the learner crashed mid-cycle")
        assert robot.chain.writes == writes
        robot.bus.packets.ping(robot.bus.port, 1)
        assert robot.emulator.servo(1).get("goal_position") == robot.calibration["shoulder"].to_ticks(0.0)


def test_a_servo_that_came_back_still_gets_its_torque_off():
    robot = make_robot()
    with pytest.raises(HalConnectionError):
        with robot:
            robot.emulator.unplug(3)
            robot.clock.sleep(0.01)
            try:
                robot.arm.read()
            finally:
                robot.emulator.plug(3)  # a loose connector: it answers again by the time we disable
    assert set(torque(robot).values()) == {0}


def test_dropped_bytes_are_retried_too():
    with make_robot() as robot:
        robot.emulator.faults = Faults(drop_byte_rate=0.002, seed=5)
        for i in range(40):
            with robot.control_cycle():
                robot.arm.command({"wrist": 0.1 * (i % 2)})
        assert robot.counters.retries > 0


def test_disable_turns_torque_off_and_stops_the_wheels_enable_restores():
    with make_robot() as robot:
        robot.base.set_velocity({"m1": 1.5, "m2": 1.5})
        robot.disable()
        snap = robot.emulator.snapshot()
        assert {s["torque_enable"] for s in snap.values()} == {0}
        assert snap[7]["goal_velocity"] == 0 and snap[7]["present_velocity"] == 0
        robot.enable()
        assert {s["torque_enable"] for s in robot.emulator.snapshot().values()} == {1}


def test_final_state_file_scheduled_unplug_and_diagnostics(tmp_path):
    final = tmp_path / "final.json"
    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    faults = dataclasses.replace(emulator.faults, unplug_id=3, unplug_after_s=3.0)
    emulator = dataclasses.replace(emulator, final_state=final, faults=faults)
    robot = EmulatedRobot(description, config, emulator, sim_table=loaded.sim_table)
    with pytest.raises(HalConnectionError, match=r"servo 3 \(wrist\)"):
        with robot:
            deadline = robot.clock.now() + 6.0
            while robot.clock.now() < deadline:
                robot.arm.read()
                robot.clock.sleep(0.05)
    state = json.loads(final.read_text())
    assert state["3"]["torque_enable"] == 1 and {s["torque_enable"] for k, s in state.items() if k != "3"} == {0}
    info = robot.diagnostics()
    assert info["bus"]["lost_servos"] == [3] and info["bus"]["retries"] >= robot.config.retries
    assert info["emulator"]["clock"] == "host" and "twin" in info


def test_the_real_robot_needs_its_own_config_and_refuses_the_emulated_one(tmp_path):
    with pytest.raises(ConfigError, match=r"pass --config config/robot.toml .* or use --backend emulated"):
        create_robot("serial")
    with pytest.raises(ConfigError, match="use --backend emulated"):
        SerialRobot.from_config(DEFAULT_CONFIG)


def test_the_driver_imports_nothing_of_its_emulators_and_works_without_pty():
    """backends.serial with pty and termios blocked (as on Windows) imports, and pulls in no emulator."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['pty'] = None; sys.modules['termios'] = None\n"
            "import backends.serial, backends.serial.servo_calibrator\n"
            "bad = sorted(m for m in sys.modules if m.startswith(("
            "'backends.emulated', 'backends.sim')))\n"
            "assert not bad, bad\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
