"""The sim servo's motion profile: a trapezoid that starts and stops within its acceleration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from backends.sim.world import _Profile

from .helpers import ideal_robot

DT = 1 / 240


def run(profile: _Profile, limit: int = 10_000) -> np.ndarray:
    qs = [profile.q]
    for _ in range(limit):
        done = profile.advance(DT)
        qs.append(profile.q)
        if done:
            return np.array(qs)
    raise AssertionError("the profile never reached its goal")


@pytest.mark.parametrize("distance", [0.05, 0.4, 1.5, -0.9])
def test_trapezoid_reaches_the_goal_within_its_limits(distance):
    q = run(_Profile(goal=distance, force=1.0, max_velocity=4.0, acceleration=40.0, q=0.0, v=0.0))
    assert q[-1] == distance
    v = np.diff(q) / DT
    assert np.abs(v).max() <= 4.0 + 1e-9
    # Within one step's velocity change of the limit (the last step lands on the goal exactly).
    assert np.abs(np.diff(v[:-1])).max() / DT <= 40.0 + 1e-6
    # About the time a continuous trapezoid takes: t = d/v + v/a, or 2 sqrt(d/a) when it cannot cruise.
    d = abs(distance)
    ideal = d / 4.0 + 4.0 / 40.0 if d > 4.0 ** 2 / 40.0 else 2 * math.sqrt(d / 40.0)
    assert abs(len(v) * DT - ideal) < 0.03


def test_a_moving_start_slows_down_before_it_turns_back():
    """A new goal behind a joint moving forward: the setpoint goes on a little, then comes back."""
    profile = _Profile(goal=0.0, force=1.0, max_velocity=4.0, acceleration=40.0, q=0.0, v=2.0)
    q = run(profile)
    assert q.max() == pytest.approx(2.0 ** 2 / (2 * 40.0), abs=0.01)
    assert q[-1] == 0.0


def robot_with(acceleration: float, max_velocity: float):
    robot = ideal_robot()
    robot.world.config = dataclasses.replace(robot.world.config, arm_acceleration=acceleration)
    for joint in ("shoulder", "elbow", "wrist"):
        robot.arm.specs[joint] = dataclasses.replace(robot.arm.specs[joint], max_velocity=max_velocity)
    robot.connect()
    robot.enable()
    return robot


def peak_acceleration(robot, goal: dict[str, float]) -> tuple[float, bool]:
    """Largest shoulder acceleration (rad/s^2, over 20 ms windows) while the HAL moves to ``goal``."""
    speeds = []
    step = robot.world.step

    def recording_step(n=1):
        step(n)
        speeds.append(robot.world.joint_states(("shoulder",))[0][1])

    robot.world.step = recording_step
    try:
        reached = robot.arm.move(goal, timeout=3.0).reached
    finally:
        robot.world.step = step
    return float(np.abs(np.diff(speeds)).max() / 0.02), reached


def test_the_arm_follows_its_profile_and_a_bare_servo_jerks():
    """Through the HAL: with a profile the shoulder's acceleration stays near the configured one;
    without it only the torque limit bounds it (about 80 rad/s^2 measured this way)."""
    goal = {"shoulder": 0.6}
    smooth = robot_with(acceleration=20.0, max_velocity=3.0)
    try:
        peak, reached = peak_acceleration(smooth, goal)
        assert reached and peak < 25.0
    finally:
        smooth.close()
    bare = robot_with(acceleration=0.0, max_velocity=3.0)
    try:
        peak, reached = peak_acceleration(bare, goal)
        assert reached and peak > 50.0
    finally:
        bare.close()


def test_a_compliant_move_blocked_by_the_floor_holds_where_it_stopped():
    """The hold after a blocked compliant move is a new goal: its profile starts where the joint is,
    not from a setpoint that ran on past the obstacle, so the arm does not push on at full torque."""
    robot = robot_with(acceleration=30.0, max_velocity=3.0)
    try:
        robot.arm.move({"shoulder": 0.0, "elbow": 0.2, "wrist": 0.3}, timeout=3.0)
        result = robot.arm.move({"wrist": 2.3}, timeout=3.0, effort=0.15)
        assert not result.reached  # the hand met the floor
        stopped = robot.arm.read()["wrist"]
        robot.clock.sleep(0.5)
        assert abs(robot.arm.read()["wrist"] - stopped) < 0.02
    finally:
        robot.close()
