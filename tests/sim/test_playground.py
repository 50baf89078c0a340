"""The caretaker: a ball put in the gripper stays held while the arm moves; scatter, remove, reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_hal import HalError, Region


def test_place_in_gripper_then_arm_moves_keep_the_ball(fresh):
    robot = fresh
    robot.playground.place_in_gripper()
    assert robot.arm.tactile().contact
    assert robot.oracle.holding(min_lift=0.03)
    assert np.linalg.norm(robot.oracle.toy_positions()[0] - robot.oracle.gripper_position()) < 0.01
    rng = np.random.default_rng(5)
    specs = robot.arm.specs
    for _ in range(6):  # babbling as in stage 3: shoulder and elbow, wrist and gripper fixed
        target = {n: rng.uniform(specs[n].lower, specs[n].upper) for n in ("shoulder", "elbow")}
        move = robot.arm.move(target)
        assert move.reached, f"arm did not reach {target}"
        robot.clock.sleep(0.2)
        # The lowest babbling poses carry the ball about 1 cm above the floor.
        assert robot.arm.tactile().contact and robot.oracle.holding(min_lift=0.005), f"dropped at {target}"
        assert np.linalg.norm(robot.oracle.toy_positions()[0] - robot.oracle.gripper_position()) < 0.015
    # The wrist may move too (stage 4) without losing it.
    assert robot.arm.move({"wrist": 1.0}).reached and robot.oracle.holding(min_lift=0.03)


def test_place_in_gripper_refuses_when_the_gripper_is_at_the_floor(fresh):
    robot = fresh
    robot.arm.move({"shoulder": 0.0, "elbow": 0.2, "wrist": 1.2})
    assert robot.oracle.gripper_position()[2] < robot.config.toy_radius
    with pytest.raises(HalError, match="too low"):
        robot.playground.place_in_gripper()
    assert len(robot.oracle.toy_positions()) == 0


def test_scatter_places_apart_resting_inside_the_region(fresh):
    robot = fresh
    region = robot.playground.regions["beyond_reach"]
    assert robot.playground.scatter(6, region) == 6
    placed = robot.oracle.toy_positions()
    robot.clock.sleep(1.0)
    settled = robot.oracle.toy_positions()
    assert np.abs(settled - placed).max() < 0.002, "toys moved after placement: not resting"
    assert np.allclose(settled[:, 2], robot.config.toy_radius, atol=0.002)
    r = np.hypot(settled[:, 0], settled[:, 1])
    bearing = np.arctan2(settled[:, 1], settled[:, 0])
    assert np.all((r >= region.r_min - 1e-3) & (r <= region.r_max + 1e-3))
    assert np.all((bearing >= region.bearing_min - 1e-3) & (bearing <= region.bearing_max + 1e-3))
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(settled) for b in settled[i + 1:]]
    assert min(gaps) >= 2 * robot.config.toy_radius + robot.config.toy_gap - 1e-6
    # More scattered later keep clear of those already there.
    assert robot.playground.scatter(2, region) == 2
    assert len(robot.oracle.toy_positions()) == 8


def test_scatter_reports_what_fits(fresh):
    tiny = Region(0.25, 0.26, -0.05, 0.05)
    placed = fresh.playground.scatter(5, tiny)
    assert 1 <= placed < 5
    assert len(fresh.oracle.toy_positions()) == placed
    assert fresh.playground.scatter(0, tiny) == 0


def test_scatter_spreads_over_the_region(fresh):
    region = fresh.playground.regions["reach"]
    fresh.playground.scatter(8, region)
    toys = fresh.oracle.toy_positions()
    bearing = np.arctan2(toys[:, 1], toys[:, 0])
    assert bearing.min() < 0 < bearing.max()


def test_remove_toys_and_reset(fresh):
    robot = fresh
    robot.playground.scatter(3, robot.playground.regions["reach"])
    robot.playground.remove_toys()
    assert robot.oracle.toy_positions().shape == (0, 3)
    robot.playground.scatter(2, robot.playground.regions["reach"])
    robot.base.drive({"m1": 3.0, "m2": 5.0})
    robot.arm.move({"shoulder": 0.5, "elbow": -0.7, "wrist": 1.5, "gripper": 0.2})
    robot.head.move({"pan": 0.6, "tilt": -0.9})
    assert math.hypot(*robot.oracle.base_pose()[:2]) > 0.05
    robot.playground.reset()
    assert robot.oracle.toy_positions().shape == (0, 3)
    assert np.allclose(robot.oracle.base_pose(), robot.config.start_pose, atol=1e-6)
    robot.clock.sleep(0.5)  # nothing moves off home afterwards: the servos hold it
    for group in (robot.head, robot.arm):
        for name, q in group.read().items():
            assert q == pytest.approx(group.specs[name].home, abs=0.01), name
    assert np.allclose(robot.oracle.base_pose(), robot.config.start_pose, atol=0.003)


def test_reset_while_driving_leaves_everything_at_rest(fresh):
    robot = fresh
    robot.base.set_velocity({"m1": 8.0, "m2": 4.0})
    robot.clock.sleep(0.15)
    before = robot.base.odometry().positions
    robot.playground.reset()
    odo = robot.base.odometry()
    assert all(v == 0.0 for v in odo.velocities.values())
    assert odo.positions == before  # odometry accumulates across resets
    robot.clock.sleep(0.3)
    assert np.allclose(robot.oracle.base_pose(), robot.config.start_pose, atol=0.003)


def test_place_in_gripper_puts_a_wandered_robot_back_on_its_mark(fresh):
    robot = fresh
    world = robot.world
    world.set_base_pose(1.5, -0.8, 0.7)  # far off the mat, as after thousands of put-downs
    robot.clock.sleep(0.1)
    robot.playground.place_in_gripper()
    x, y, yaw = robot.oracle.base_pose()
    assert math.hypot(x, y) < 0.01 and abs(yaw) < 0.01
    assert robot.arm.tactile().contact
    world.set_base_pose(0.3, 0.2, 0.0)  # near the mark: left where it is
    robot.clock.sleep(0.1)
    robot.playground.place_in_gripper()
    assert robot.oracle.base_pose()[0] == pytest.approx(0.3, abs=0.01)


def _put_down(robot, effort):
    """Lower a held toy onto the floor from a reaching pose; returns (stopped short of the limit,
    how far the chassis moved in mm, the toy's height in mm)."""
    robot.arm.move({"shoulder": 0.0, "elbow": 0.05, "wrist": 0.3})
    robot.playground.place_in_gripper()
    before = np.array(robot.world.base_pose()[:2])
    result = robot.arm.move({"wrist": 1.9}, timeout=3.0, effort=effort)
    robot.clock.sleep(0.5)
    moved = float(np.linalg.norm(np.array(robot.world.base_pose()[:2]) - before)) * 1000
    return not result.reached, moved, float(robot.oracle.toy_positions()[0, 2]) * 1000


def test_a_compliant_wrist_stops_on_the_floor_where_full_torque_pushes_the_robot_away(fresh):
    stopped, moved, height = _put_down(fresh, effort=0.1)
    assert stopped and moved < 2.0
    assert height == pytest.approx(1000 * fresh.world.config.toy_radius, abs=1.0)  # resting on the floor
    assert fresh.arm.tactile().contact
    fresh.playground.remove_toys()
    _, pushed, _ = _put_down(fresh, effort=None)
    assert pushed > 3 * max(moved, 1.0)


def test_the_caretaker_needs_only_its_small_protocol(fresh):
    from backends.sim.playground import PlaygroundRobot, SimPlayground

    assert isinstance(fresh, PlaygroundRobot)
    view = type("View", (), {"world": fresh.world, "arm": fresh.arm, "clock": fresh.clock,
                             "lifecycle": fresh.lifecycle, "reset_joints": lambda self: None})()
    assert isinstance(view, PlaygroundRobot)
    caretaker = SimPlayground(view, fresh.playground.regions)  # no SimRobot needed
    assert caretaker.scatter(1, fresh.playground.regions["reach"]) == 1
