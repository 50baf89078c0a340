"""The grasp reflex is an ordinary, stepped and counted HAL operation (on the in-memory robot)."""

import dataclasses

import pytest

from backends.memory import MemoryRobot
from robot_hal import LifecycleError, TactileReading


@pytest.fixture
def robot():
    with MemoryRobot.from_config() as r:
        grip = r.arm.specs["gripper"]
        r.arm.specs["gripper"] = dataclasses.replace(grip, max_step=0.1)  # so the close takes several steps
        r.arm.move({"gripper": grip.upper})
        yield r


def record_goals(arm):
    """Every goal the base class writes, beside the gripper's position just before it."""
    sent = []
    original = arm._write_goals
    arm._write_goals = lambda goals: (sent.append((arm.q["gripper"], dict(goals))), original(goals))
    return sent


def test_reflex_closes_step_by_step_until_touch(robot):
    arm = robot.arm
    arm._tactile = lambda: TactileReading(arm.q["gripper"] < 0.6, 0.0, robot.clock.now())
    sent = record_goals(arm)
    t0 = robot.clock.now()
    reading = arm.grasp_reflex(timeout=2.0, settle=0.1)
    assert reading.contact
    assert 0.4 < arm.q["gripper"] < 0.6  # stopped near the toy (nothing blocks a memory finger), not at 0
    assert len(sent) > 3 and all(abs(goal["gripper"] - q) <= 0.1 + 1e-9 for q, goal in sent)
    assert not robot.counters.clamps  # steps within max_step are not clamps
    assert robot.clock.now() - t0 < 1.0


def test_reflex_gives_up_after_timeout_and_waits_settle(robot):
    t0 = robot.clock.now()
    reading = robot.arm.grasp_reflex(timeout=0.5, settle=0.2)
    assert not reading.contact  # the memory arm feels nothing
    assert robot.clock.now() - t0 == pytest.approx(0.7, abs=0.03)
    assert robot.arm.read()["gripper"] == pytest.approx(robot.arm.specs["gripper"].lower, abs=0.01)


def test_reflex_needs_enable():
    r = MemoryRobot.from_config()
    r.connect()
    with pytest.raises(LifecycleError, match="enable"):
        r.arm.grasp_reflex()
    r.close()


def test_compliant_move_holds_within_limits(robot):
    arm = robot.arm
    upper = arm.specs["wrist"].upper
    real = arm._read_positions
    arm._read_positions = lambda: real() | {"wrist": upper + 0.5}  # pushed beyond its limit
    sent = record_goals(arm)
    arm.move({"wrist": upper}, effort=0.5, timeout=0.2)
    assert sent[-1][1] == {"wrist": upper}  # the hold is limit-checked like any goal
    assert robot.counters.clamps["wrist"] == 1
