"""Health during a run: the emulator schedules an overload, a supply sag, an over-temperature; the
serial robot's poll (or the servos' alert bit) stops the robot with one line and torque off."""

from __future__ import annotations

import logging

import pytest

from backends.emulated import EmulatedRobot
from backends.emulated.dynamixel import ScheduledFault
from robot_hal import DeviceFaultError


def run_until_fault(robot: EmulatedRobot, seconds: float = 5.0) -> None:
    """What a learner does: move and read, one control period after another."""
    deadline = robot.clock.now() + seconds
    k = 0
    while robot.clock.now() < deadline:
        robot.arm.command({"shoulder": 0.2 if k % 50 < 25 else -0.2})
        robot.clock.sleep(0.02)
        robot.arm.read()
        k += 1


@pytest.mark.parametrize(("fault", "message"), [
    (ScheduledFault(1.0, 2, "overload"), r"servo 2 \(elbow\): hardware error status 0x20: overload"),
    (ScheduledFault(1.0, -1, "supply_sag", 6.0), r"input voltage"),
    (ScheduledFault(1.0, 3, "overheat", 75), r"servo 3 \(wrist\): temperature 75 C above 70 C during the run"),
    (ScheduledFault(1.0, 4, "overheat", 95), r"servo 4 \(gripper\): hardware error status 0x04: overheating"),
])
def test_a_fault_mid_run_stops_the_robot_with_one_line_and_torque_off(fault, message):
    robot = EmulatedRobot.from_config()
    with pytest.raises(DeviceFaultError, match=message) as err:
        with robot:
            robot.emulator.schedule(ScheduledFault(robot.emulator.clock() + fault.at, fault.dxl_id, fault.kind,
                                                   fault.value))
            run_until_fault(robot)
    assert "\n" not in str(err.value)
    snap = robot.emulator.snapshot()
    assert {i: s["torque_enable"] for i, s in snap.items()} == {i: 0 for i in snap}


def test_near_a_limit_is_a_warning_and_the_run_goes_on(caplog):
    with EmulatedRobot.from_config() as robot:
        robot.emulator.schedule(ScheduledFault(robot.emulator.clock() + 0.5, -1, "supply_sag", 10.3))
        with caplog.at_level(logging.WARNING, logger="backends.serial"):
            run_until_fault(robot, 2.0)
        polls = robot.health_polls
    assert polls >= 2  # about once a second (health_period_s), within the reads the run makes anyway
    assert "10.3 V" in caplog.text and "near the limits" in caplog.text


def test_a_camera_fault_names_no_servo(tmp_path):
    from backends.emulated import DEFAULT_CONFIG
    from robot_hal import ConfigError

    config = tmp_path / "emulated.toml"
    config.write_text(DEFAULT_CONFIG.read_text() + '\n[[emulator.faults.events]]\nkind = "frozen_camera"\n'
                                                   "after_s = 1.0\nid = 3\n")
    with pytest.raises(ConfigError, match="frozen_camera: a camera fault names no servo"):
        EmulatedRobot.from_config(config)
