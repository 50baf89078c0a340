"""The developmental constraints, enforced: the learner sees the robot only through this layer.

Until a constraint is lifted, what it locks stays locked: a command naming a locked joint raises
``ConstraintError``, images arrive at the reduced resolution, touch cannot be read, and the wheels are
disabled. What each constraint locks is declared once, in ``lcas.STAGES``.

Every part is forwarded explicitly (no ``__getattr__``): what the layer does not offer, the learner
cannot reach. The one way around it is :attr:`ConstrainedRobot.unwrapped`, as Gymnasium's
``Wrapper.unwrapped``; each use says why it is not the learner's.
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2

from devlearn.learning.lcas import STAGES
from robot_hal import (
    Arm,
    Clock,
    CommandResult,
    ConstraintError,
    HandMarker,
    JointGroup,
    JointSpec,
    MoveResult,
    Playground,
    Robot,
    StereoCameraModel,
    StereoFrame,
    StereoHead,
    TactileReading,
    WheelBase,
    WheelOdometry,
)

# What each constraint holds while it is in force: joint names, "resolution", "tactile", the wheels.
LOCKS: dict[str, tuple[str, ...]] = {c.name: c.locks for c in STAGES}


class ConstrainedJoints:
    """A joint group as the learner sees it: reads pass, a command naming a locked joint raises."""

    def __init__(self, group: JointGroup, layer: ConstrainedRobot):
        self._group = group
        self._layer = layer

    @property
    def names(self) -> tuple[str, ...]:
        return self._group.names

    @property
    def specs(self) -> dict[str, JointSpec]:
        return self._group.specs

    def read(self) -> dict[str, float]:
        return self._group.read()

    def _check(self, targets: Mapping[str, float]) -> None:
        locked = [n for n in targets if self._layer.is_locked(n)]
        if locked:
            raise ConstraintError(f"{self._group.group}: joint(s) {', '.join(locked)} are locked by a "
                                  f"developmental constraint that is not lifted yet")

    def command(self, targets: Mapping[str, float]) -> CommandResult:
        self._check(targets)
        return self._group.command(targets)

    def move(self, targets: Mapping[str, float], **kwargs) -> MoveResult:
        self._check(targets)
        return self._group.move(targets, **kwargs)


class ConstrainedHead(ConstrainedJoints):
    """The head, whose images (and camera model) are at the resolution the constraint allows."""

    _group: StereoHead

    def capture(self) -> StereoFrame:
        frame = self._group.capture()
        size = self._layer.resolution
        if size is None or size == frame.resolution:
            return frame
        shrink = lambda img: cv2.resize(img, size, interpolation=cv2.INTER_AREA)  # noqa: E731
        return StereoFrame(shrink(frame.left), shrink(frame.right), frame.stamp_left, frame.stamp_right, frame.head)

    @property
    def camera_model(self) -> StereoCameraModel:
        model = self._group.camera_model
        if self._layer.resolution is None:
            return model
        w, h = self._layer.resolution
        return StereoCameraModel(model.left.scaled(w, h), model.right.scaled(w, h), model.baseline)


class ConstrainedArm(ConstrainedJoints):
    """The arm, whose touch cannot be read until the tactile lock is lifted."""

    _group: Arm

    def tactile(self) -> TactileReading:
        if self._layer.is_locked("tactile"):
            raise ConstraintError("arm: touch is locked by a developmental constraint that is not lifted yet")
        return self._group.tactile()


class ConstrainedBase:
    """The wheels: odometry and stop always, motion only once the wheel constraint is lifted."""

    def __init__(self, base: WheelBase, layer: ConstrainedRobot):
        self._base = base
        self._layer = layer

    @property
    def names(self) -> tuple[str, ...]:
        return self._base.names

    @property
    def specs(self) -> dict[str, JointSpec]:
        return self._base.specs

    def odometry(self) -> WheelOdometry:
        return self._base.odometry()

    def stop(self) -> None:
        self._base.stop()  # the safe action is never locked

    def _check(self) -> None:
        if any(self._layer.is_locked(w) for w in self._base.names):
            raise ConstraintError("base: the wheel constraint is not lifted yet")

    def set_velocity(self, velocities: Mapping[str, float]) -> CommandResult:
        self._check()
        return self._base.set_velocity(velocities)

    def drive(self, increments: Mapping[str, float], **kwargs) -> MoveResult:
        self._check()
        return self._base.drive(increments, **kwargs)


class ConstrainedRobot:
    """A view of ``robot`` with every constraint in force; ``lift(name)`` releases one."""

    def __init__(self, robot: Robot, lowest_resolution: tuple[int, int]):
        self._robot = robot
        self.lifted: list[str] = []
        self.resolution: tuple[int, int] | None = lowest_resolution
        self.head = ConstrainedHead(robot.head, self)
        self.arm = ConstrainedArm(robot.arm, self)
        self.base = ConstrainedBase(robot.base, self)

    @property
    def unwrapped(self) -> Robot:
        """The robot without any constraint: the escape hatch, for what is not the learner's to be
        constrained (the evaluation's ground truth). Every use says why."""
        return self._robot

    @property
    def clock(self) -> Clock:
        return self._robot.clock

    @property
    def playground(self) -> Playground:
        """The caretaker is not the learner: what it does is not constrained."""
        return self._robot.playground

    @property
    def marker(self) -> HandMarker | None:
        """The hand marker the robot is built with (its colour seeds what the learner learns of it)."""
        return self._robot.description.marker

    @property
    def locked(self) -> set[str]:
        """Everything still locked: the locks of every constraint not lifted yet."""
        return {lock for name, locks in LOCKS.items() if name not in self.lifted for lock in locks}

    def is_locked(self, part: str) -> bool:
        return part in self.locked

    def go_home(self, timeout: float = 5.0) -> bool:
        """Wheels stopped, head and arm at home: the rest pose each round of play starts from, and
        where a locked joint is held, so no constraint forbids it."""
        return self._robot.go_home(timeout=timeout)

    def hold_locked_at(self, targets: Mapping[str, float], timeout: float = 3.0) -> MoveResult:
        """Put locked arm joints at the angle their constraint holds them at (hand-eye holds the wrist
        at ``wrist_fixed``): the one move a locked joint makes. A free joint here raises: move it with
        ``arm.move``."""
        free = [n for n in targets if not self.is_locked(n)]
        if free:
            raise ConstraintError(f"arm: joint(s) {', '.join(free)} are not locked; hold_locked_at is for "
                                  "locked joints only")
        return self._robot.arm.move(targets, timeout=timeout)

    def set_resolution(self, size: tuple[int, int] | None) -> None:
        """Stage 1 raises the resolution level by level; None = the camera's native resolution."""
        native = self._robot.head.camera_model.left
        self.resolution = None if size is None or size == (native.width, native.height) else size

    def lift(self, constraint: str) -> None:
        if constraint not in LOCKS:
            raise ValueError(f"unknown constraint {constraint!r}")
        if constraint in self.lifted:
            return
        self.lifted.append(constraint)
        if "resolution" in LOCKS[constraint]:
            self.resolution = None
