"""The front wheels drive and turn the base the way the commands say (oracle base pose)."""

from __future__ import annotations

import math

import pytest


def test_forward_drive_moves_straight_ahead(fresh):
    robot = fresh
    x0, y0, yaw0 = robot.oracle.base_pose()
    odo0 = robot.base.odometry().positions
    move = robot.base.drive({"m1": 6.0, "m2": 6.0})
    assert move.reached
    robot.clock.sleep(0.2)  # drive() ends by commanding a stop; let it take effect
    x, y, yaw = robot.oracle.base_pose()
    travelled = robot.description.wheel_radius * 6.0
    assert x - x0 == pytest.approx(travelled, rel=0.1)
    assert abs(y - y0) < 0.01 and abs(yaw - yaw0) < 0.03
    odo = robot.base.odometry()
    assert odo.positions["m1"] - odo0["m1"] == pytest.approx(6.0, abs=0.1)
    assert all(abs(v) < 0.05 for v in odo.velocities.values())


def test_backward_velocity_command(fresh):
    robot = fresh
    x0, _, _ = robot.oracle.base_pose()
    for _ in range(10):  # keep feeding the deadman
        robot.base.set_velocity({"m1": -5.0, "m2": -5.0})
        robot.clock.sleep(0.1)
    assert robot.base.odometry().velocities["m1"] == pytest.approx(-5.0, abs=0.3)
    robot.base.stop()
    robot.clock.sleep(0.3)
    expected = -5.0 * 1.0 * robot.description.wheel_radius  # 1 s at -5 rad/s
    assert robot.oracle.base_pose()[0] - x0 == pytest.approx(expected, rel=0.15)


@pytest.mark.parametrize("sign", [+1, -1])
def test_opposite_wheels_turn_on_the_spot(fresh, sign):
    robot = fresh
    # Right wheel forward, left back: counter-clockwise (positive yaw) about the front axle midpoint.
    increment = 4.0
    robot.base.drive({"m1": -sign * increment, "m2": sign * increment})
    x, y, yaw = robot.oracle.base_pose()
    expected = 2 * increment * robot.description.wheel_radius / robot.description.track
    assert sign * yaw == pytest.approx(expected, rel=0.15)
    assert math.hypot(x, y) < 0.04  # it pivots about the front axle midpoint (some slip)


def test_arc_turns_toward_the_slower_wheel(fresh):
    robot = fresh
    robot.base.drive({"m1": 3.0, "m2": 6.0})  # right wheel faster: curve left
    x, y, yaw = robot.oracle.base_pose()
    assert x > 0.1 and y > 0.01 and yaw > 0.2


def test_toys_stay_put_in_the_base_frame_of_the_world(fresh):
    """Toy positions are reported in the base frame: driving toward a toy brings it closer."""
    robot = fresh
    robot.playground.place_toy(0.8, 0.0)
    robot.clock.sleep(0.1)
    before = robot.oracle.toy_positions()[0]
    robot.base.drive({"m1": 5.0, "m2": 5.0})
    after = robot.oracle.toy_positions()[0]
    assert before[0] - after[0] == pytest.approx(5.0 * robot.description.wheel_radius, rel=0.1)
    assert after[1] == pytest.approx(before[1], abs=0.02)  # a slight heading drift over 0.6 m
