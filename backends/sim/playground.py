"""The simulated caretaker (toys in, toys out, reset) and the ground-truth oracle.

The oracle is for evaluation only: the learner must never learn from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from backends.sim.world import FINGER_JOINTS, World
from robot_hal import Arm, Clock, HalError, LifecycleError, Oracle, Playground, Region
from robot_hal.devices import Lifecycle

# How long the grasp reflex may take to close on a placed toy (simulated s).
GRASP_REFLEX_S = 1.0
# How far (rad of bearing) the distractor lies beside the toy it is put next to.
DISTRACTOR_BEARING = 0.35
# After the reflex the toy is let go of by the caretaker and must stay held this long (s).
SETTLE_S = 0.1
# The caretaker puts the robot back on its mark when it has wandered this far (m) from it: hands
# working on the floor push the chassis a few millimetres per put-down, and a long run drifts off.
MAT_RADIUS = 1.0


def _require_world(world: World, what: str) -> None:
    if not world.connected:
        raise LifecycleError(f"{what}: robot is not connected (call connect() first)")


@runtime_checkable
class PlaygroundRobot(Protocol):
    """What the simulated caretaker needs of the robot it plays with: the world the toys are in, the
    arm whose grasp reflex closes on a toy, the clock, the lifecycle, and a way to put the joints at
    home. SimRobot is one; the emulated robot's twin offers a view of its own."""

    world: World
    arm: Arm
    clock: Clock
    lifecycle: Lifecycle

    def reset_joints(self) -> None: ...


class SimPlayground(Playground):
    def __init__(self, robot: PlaygroundRobot, regions: Mapping[str, Region]):
        self.robot = robot
        self.world = robot.world
        self.regions = regions

    def place_in_gripper(self) -> None:
        """Open the gripper, put a ball between the fingers at the current arm pose, close on it.

        The caretaker holds the ball still while the fingers close, then lets go; returns once the
        ball is held (both fingers touch it). Raises HalError when the gripper is too low to hold a
        ball or the reflex did not grasp it (the ball is then removed again). A toy already in the
        gripper is dropped when it opens. A robot that has wandered off its play mat is put back on
        its start pose first."""
        robot, world = self.robot, self.world
        robot.lifecycle.require_enabled("playground.place_in_gripper")
        x, y, _ = world.base_pose()
        start = world.config.start_pose
        if math.hypot(x - start[0], y - start[1]) > MAT_RADIUS:
            world.set_base_pose(*start)
            robot.clock.sleep(SETTLE_S)
        grip = robot.arm.specs["gripper"]
        robot.arm.move({"gripper": grip.upper}, timeout=2.0)
        centre = world.grasp_point()
        radius = world.config.toy_radius
        height = float(world.to_base(centre)[2])
        if height < radius + 0.005:
            raise HalError(f"playground.place_in_gripper: the gripper is {height:.3f} m above the floor, "
                           f"too low to hold a {2 * radius:.3f} m ball; raise the arm first")
        toy = world.add_toy(centre)
        pin = world.hold_in_place(toy)
        try:
            # The reflex closes toward the gripper's own lower limit, then lets the squeeze build up
            # before the caretaker lets go.
            robot.arm.grasp_reflex(timeout=GRASP_REFLEX_S, settle=SETTLE_S)
        finally:
            world.release(pin)
        robot.clock.sleep(SETTLE_S)
        if not robot.arm.tactile().contact:
            world.remove_toy(toy)
            raise HalError("playground.place_in_gripper: the gripper did not close on the ball")

    def scatter(self, n: int, region: Region) -> int:
        """Place up to ``n`` balls at seeded random spots of ``region`` (base frame), resting on the
        floor, apart from each other and from the robot. Returns how many were placed."""
        world = self.world
        _require_world(world, "playground.scatter")
        if n <= 0:
            return 0
        radius, gap = world.config.toy_radius, world.config.toy_gap
        existing = list(world.to_base(world.toy_world_positions())) if world.toys else []
        placed = 0
        for _ in range(200 * n):
            if placed == n:
                break
            # Area-uniform in the annular sector.
            r = math.sqrt(world.rng.uniform(region.r_min ** 2, region.r_max ** 2))
            bearing = world.rng.uniform(region.bearing_min, region.bearing_max)
            spot = np.array([r * math.cos(bearing), r * math.sin(bearing), radius])
            if any(np.linalg.norm(spot[:2] - q[:2]) < 2 * radius + gap for q in existing):
                continue
            toy = world.add_toy(world.to_world(spot))
            if world.touches_robot(toy, gap):
                world.remove_toy(toy)
                continue
            existing.append(spot)
            placed += 1
        if placed:
            self._add_distractor(existing[-1])
        return placed

    def _add_distractor(self, beside: np.ndarray) -> None:
        """With ``distractor`` on, a ball of another colour on the floor 0.35 rad of bearing beside the
        toy, toward the robot's heading (both in view at once): the learner must not take it for the toy."""
        world = self.world
        if not world.config.distractor or world.distractors:
            return
        r, bearing = float(np.hypot(beside[0], beside[1])), float(np.arctan2(beside[1], beside[0]))
        bearing += -DISTRACTOR_BEARING if bearing > 0 else DISTRACTOR_BEARING
        spot = np.array([r * math.cos(bearing), r * math.sin(bearing), world.config.toy_radius])
        world.add_distractor(world.to_world(spot))

    def place_toy(self, x: float, y: float) -> None:
        """Put one ball on the floor at (x, y) of the base frame (for scripted tests and evaluation)."""
        world = self.world
        _require_world(world, "playground.place_toy")
        spot = np.array([x, y, world.config.toy_radius])
        world.add_toy(world.to_world(spot))
        self._add_distractor(spot)

    def remove_toys(self) -> None:
        _require_world(self.world, "playground.remove_toys")
        self.world.remove_toys()

    def reset(self) -> None:
        """Toys removed, chassis at the start pose, every joint at home (teleported, at rest)."""
        robot, world = self.robot, self.world
        _require_world(world, "playground.reset")
        world.remove_toys()
        world.set_base_pose(*world.config.start_pose)
        robot.reset_joints()


class SimOracle(Oracle):
    """Ground truth of the simulation, in the robot base frame. EVALUATION ONLY."""

    def __init__(self, robot: PlaygroundRobot):
        self.robot = robot
        self.world = robot.world

    def toy_positions(self) -> np.ndarray:
        _require_world(self.world, "oracle.toy_positions")
        if not self.world.toys:
            return np.zeros((0, 3))
        return self.world.to_base(self.world.toy_world_positions())

    def gripper_position(self) -> np.ndarray:
        _require_world(self.world, "oracle.gripper_position")
        return self.world.to_base(self.world.grasp_point())

    def held_toys(self, min_lift: float = 0.0) -> list[int]:
        """Indices (into ``toy_positions()``) of toys touching both fingers with their bottom at least
        ``min_lift`` above the floor."""
        _require_world(self.world, "oracle.held_toys")
        left, right = self.world.finger_contacts()
        both = set(left) & set(right)
        heights = self.toy_positions()[:, 2] - self.world.config.toy_radius
        return [i for i, body in enumerate(self.world.toys) if body in both and heights[i] >= min_lift]

    def holding(self, min_lift: float = 0.03) -> bool:
        return bool(self.held_toys(min_lift))

    def base_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the robot base frame in the world (m, m, rad)."""
        _require_world(self.world, "oracle.base_pose")
        return self.world.base_pose()

    def camera_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """4x4 poses of the left and right optical frames (OpenCV axes) in the base frame."""
        _require_world(self.world, "oracle.camera_poses")
        x, y, yaw = self.world.base_pose()
        c, s = math.cos(yaw), math.sin(yaw)
        world_from_base = np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        base_from_world = np.linalg.inv(world_from_base)
        left, right = self.world.camera_poses()
        return base_from_world @ left, base_from_world @ right

    def finger_joints(self) -> tuple[float, float]:
        """Opening of each finger (m), left and right."""
        _require_world(self.world, "oracle.finger_joints")
        (left, _), (right, _) = self.world.joint_states(FINGER_JOINTS)
        return left, right
