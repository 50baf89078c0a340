"""The HAL base classes' safety behaviour, on the in-memory robot."""

import math

import pytest

from backends.memory import MemoryRobot
from robot_hal import CommandError, LifecycleError


@pytest.fixture
def robot():
    with MemoryRobot.from_config() as r:
        yield r


def test_command_clamps_to_limit_and_max_step(robot):
    spec = robot.arm.specs["wrist"]
    assert spec.upper - spec.home > spec.max_step  # so the limit and the step both bind
    result = robot.arm.command({"wrist": spec.upper + 5})
    reasons = {c.reason for c in result.clamps}
    assert reasons == {"limit", "max_step"}
    assert result.sent["wrist"] == pytest.approx(spec.home + spec.max_step)
    assert robot.counters.clamps["wrist"] == 2


def test_within_limits_is_not_clamped(robot):
    result = robot.arm.command({"elbow": 0.2})
    assert not result.clamped and result.sent == {"elbow": 0.2}


def test_move_splits_long_moves_without_reporting_clamps(robot):
    spec = robot.arm.specs["shoulder"]
    result = robot.arm.move({"shoulder": spec.upper}, timeout=5)
    assert result.reached and not result.command.clamped
    assert robot.arm.read()["shoulder"] == pytest.approx(spec.upper, abs=0.01)


def test_move_beyond_limit_stops_at_limit(robot):
    spec = robot.arm.specs["shoulder"]
    result = robot.arm.move({"shoulder": spec.lower - 1.0})
    assert result.command.clamped and result.reached
    assert min(robot.arm.read()["shoulder"], 0) >= spec.lower - 1e-9


def test_move_times_out(robot):
    result = robot.arm.move({"shoulder": robot.arm.specs["shoulder"].upper}, timeout=0.1)
    assert not result.reached and result.elapsed_s == pytest.approx(0.1, abs=0.03)


def test_bad_commands(robot):
    with pytest.raises(CommandError, match="unknown joint 'nose'"):
        robot.arm.command({"nose": 1.0})
    with pytest.raises(CommandError, match="finite"):
        robot.arm.command({"elbow": math.inf})


def test_commands_need_enable():
    r = MemoryRobot.from_config()
    with pytest.raises(LifecycleError, match="not connected"):
        r.arm.read()
    r.connect()
    with pytest.raises(LifecycleError, match="enable"):
        r.arm.command({"elbow": 0.1})
    r.close()
    r.close()  # idempotent
    assert r.state == "closed"


def test_exit_disables_on_exception():
    r = MemoryRobot.from_config()
    with pytest.raises(RuntimeError):
        with r:
            r.base.set_velocity({"m1": 2.0, "m2": 2.0})
            raise RuntimeError("boom")
    assert r.state == "closed" and not r.torque
    assert r.base.velocity == {"m1": 0.0, "m2": 0.0}



def interrupt_after(call):
    """``call`` does its work, then a KeyboardInterrupt arrives (not a signal: signals_held cannot hold it)."""
    def interrupted(*args, **kwargs):
        call(*args, **kwargs)
        raise KeyboardInterrupt
    return interrupted


@pytest.mark.parametrize("step", ["wheel stop", "torque off", "both"])
def test_disable_turns_torque_off_and_stops_the_wheels_whatever_interrupts_it(step):
    r = MemoryRobot.from_config()
    r.connect()
    r.enable()
    r.base.set_velocity({"m1": 2.0, "m2": 2.0})
    if step in ("wheel stop", "both"):
        r.base._write_velocities = interrupt_after(r.base._write_velocities)
    if step in ("torque off", "both"):
        r._disable = interrupt_after(r._disable)
    with pytest.raises(KeyboardInterrupt):
        r.disable()
    assert not r.torque and r.state == "connected"
    assert r.base.velocity == {"m1": 0.0, "m2": 0.0}


def test_disable_raises_the_first_of_two_failures():
    r = MemoryRobot.from_config()
    r.connect()
    r.enable()

    def refused(_velocities):
        raise RuntimeError("wheel bus down")

    def exiting():
        raise SystemExit(3)

    r.base._write_velocities, r._disable = refused, exiting
    with pytest.raises(RuntimeError, match="wheel bus down"):
        r.disable()
    assert r.state == "connected"


def test_drive_turns_wheels_by_increment(robot):
    result = robot.base.drive({"m1": 3.0, "m2": -1.5})
    assert result.reached
    assert result.positions["m1"] == pytest.approx(3.0, abs=0.03)
    assert result.positions["m2"] == pytest.approx(-1.5, abs=0.03)
    assert robot.base.odometry().velocities == {"m1": 0.0, "m2": 0.0}


def test_drive_increment_beyond_max_step_is_clamped(robot):
    limit = robot.base.specs["m1"].max_step
    result = robot.base.drive({"m1": limit * 2, "m2": 0.0})
    assert result.command.clamped and result.positions["m1"] == pytest.approx(limit, abs=0.03)


def test_deadman_stops_wheels(robot):
    robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
    robot.clock.sleep(robot.base.deadman_s + 0.05)
    assert robot.base.odometry().velocities == {"m1": 0.0, "m2": 0.0}
    assert robot.counters.deadman_stops == 1


def test_compliant_move_limits_torque_then_holds_where_it_stopped_at_full_torque(robot):
    seen = []
    arm = robot.arm
    original = arm._set_effort
    arm._set_effort = lambda fractions: (seen.append(dict(fractions)), original(fractions))
    result = arm.move({"wrist": 1.0}, effort=0.25)
    assert result.reached
    assert seen == [{"wrist": 0.25}, {"wrist": 1.0}]
    assert arm.goal["wrist"] == pytest.approx(arm.read()["wrist"])  # holds where it is, not beyond
    with pytest.raises(CommandError, match="effort must be in"):
        arm.move({"wrist": 0.5}, effort=0.0)
    with pytest.raises(CommandError, match="effort must be in"):
        arm.move({"wrist": 0.5}, effort=1.5)
    assert len(seen) == 2  # refused before any torque changed
