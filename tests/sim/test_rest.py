"""The world at rest (World.step, ``sim.skip_rest``): while nothing but the eyes would move, only the
head's servos are integrated. What the HAL reads and the cameras see must be what full physics gives;
anything that could set something else moving must be stepped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from backends.sim import SimRobot
from backends.sim._pybullet import p
from backends.sim.config import load_config

from .helpers import IDEAL_CAMERAS, YELLOW_TOYS

SACCADES = [{"pan": 0.3 * np.sin(k), "tilt": -0.5 + 0.2 * np.cos(k)} for k in range(12)]


def robot_at_rest(skip: bool) -> SimRobot:
    description, sim, path = load_config()
    robot = SimRobot(description, dataclasses.replace(sim, skip_rest=skip, **IDEAL_CAMERAS, **YELLOW_TOYS), seed=0,
                     source=path)
    robot.connect()
    robot.enable()
    robot.go_home()
    robot.clock.sleep(1.0)
    return robot


@pytest.fixture(scope="module")
def pair():
    robots = {skip: robot_at_rest(skip) for skip in (False, True)}
    yield robots
    for robot in robots.values():
        robot.close()


def test_saccades_of_a_robot_at_rest_move_only_the_head_and_read_as_full_physics(pair):
    poses, rested = {}, {}
    for skip, robot in pair.items():
        before = robot.world.rested_steps, robot.world.steps
        poses[skip] = [(robot.head.move(goal, timeout=2.0, tolerance=0.002), robot.head.read())[1]
                       for goal in SACCADES]
        rested[skip] = (robot.world.rested_steps - before[0]) / (robot.world.steps - before[1])
    assert rested[False] == 0.0
    assert rested[True] > 0.9  # the first chunk after the goal changes is stepped
    for a, b in zip(poses[False], poses[True], strict=True):
        assert max(abs(a[n] - b[n]) for n in a) < 1e-4
    left = {skip: robot.head.capture().left.astype(int) for skip, robot in pair.items()}
    assert np.abs(left[True] - left[False]).mean() < 0.5  # the same view, but for a base that crept


def test_a_toy_dropped_beside_a_resting_robot_falls(pair):
    robot = pair[True]
    robot.playground.place_toy(0.45, 0.0)
    spot = robot.world.to_world(np.array([0.45, 0.0, 0.3]))
    toy = robot.world.add_toy(spot)  # in the air, at rest: the physics must drop it
    robot.head.move({"pan": 0.2, "tilt": -0.6}, timeout=2.0)
    robot.clock.sleep(1.0)
    height = robot.oracle.toy_positions()[robot.world.toys.index(toy), 2]
    assert height < 0.1
    robot.playground.remove_toys()


def test_an_arm_move_is_stepped(pair):
    robot = pair[True]
    before = robot.world.rested_steps, robot.world.steps
    result = robot.arm.move({"shoulder": 0.4}, timeout=3.0)
    assert result.reached
    moving = robot.world.steps - before[1]
    assert robot.world.rested_steps - before[0] < 0.5 * moving  # only once it has stopped
    robot.arm.move({"shoulder": robot.arm.specs["shoulder"].home}, timeout=3.0)


def test_a_head_near_a_toy_is_stepped(pair):
    robot = pair[True]
    world = robot.world
    above, _ = world.link_frame("tilt")
    above = above + np.array([0.0, 0.0, 0.2])
    gap = min(c[8] for c in p.getClosestPoints(world.robot, world.add_toy(above), 1.0,
                                                linkIndexA=world.joint["tilt"], physicsClientId=world.client))
    world.remove_toys()
    toy = world.add_toy(above - np.array([0.0, 0.0, gap - 0.005]))  # 5 mm over the head
    pin = world.hold_in_place(toy)
    robot.clock.sleep(0.2)
    before = robot.world.rested_steps
    robot.head.move({"pan": 0.1, "tilt": -0.45}, timeout=2.0)
    assert robot.world.rested_steps == before
    robot.world.release(pin)
    robot.playground.remove_toys()


def test_a_limp_head_is_stepped(pair):
    robot = pair[True]
    robot.disable()
    before = robot.world.rested_steps
    robot.clock.sleep(0.5)
    assert robot.world.rested_steps == before
    robot.enable()
