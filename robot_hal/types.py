"""Typed records that cross the HAL boundary. SI units: radians, rad/s, metres, seconds, newtons."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from robot_hal.configfile import bounds

# Loose physical ceilings for any joint, so a typo cannot reach a device register: no joint of this
# robot turns more than a few turns per limit, per step, or faster than ~15 turns a second.
JOINT_RANGE = 100.0  # rad (arm, head) or rad/s (wheels)
JOINT_SPEED = 100.0  # rad/s

HEAD_JOINTS = ("pan", "tilt")  # the paper's j5, j6
ARM_JOINTS = ("shoulder", "elbow", "wrist", "gripper")  # the paper's j1..j4
WHEELS = ("m1", "m2")  # the two driven front wheels, left and right
PAPER_NAMES = {"shoulder": "j1", "elbow": "j2", "wrist": "j3", "gripper": "j4", "pan": "j5", "tilt": "j6"}


@dataclass(frozen=True)
class JointSpec:
    """Limits of one joint, checked by the HAL before anything reaches a device.

    For arm and head joints positions are radians; for wheels ``lower``/``upper`` bound the
    wheel velocity in rad/s and ``max_step`` bounds one increment of wheel rotation in radians.
    """

    name: str
    lower: float = field(metadata=bounds(ge=-JOINT_RANGE, le=JOINT_RANGE))
    upper: float = field(metadata=bounds(ge=-JOINT_RANGE, le=JOINT_RANGE))
    # Largest change one command may ask for, so a bad target cannot swing a joint across its range.
    max_step: float = field(metadata=bounds(gt=0, le=JOINT_RANGE))
    # Servo speed limit (rad/s) the backend applies while moving toward a goal.
    max_velocity: float = field(metadata=bounds(gt=0, le=JOINT_SPEED))
    # Pose taken at enable() and reset().
    home: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.lower, self.upper, self.max_step, self.max_velocity, self.home)):
            raise ValueError(f"joint {self.name}: limits must be finite numbers")
        if not self.lower < self.upper:
            raise ValueError(f"joint {self.name}: lower ({self.lower}) must be below upper ({self.upper})")
        if self.max_step <= 0 or self.max_velocity <= 0:
            raise ValueError(f"joint {self.name}: max_step and max_velocity must be positive")
        if not self.lower <= self.home <= self.upper:
            raise ValueError(f"joint {self.name}: home {self.home} outside [{self.lower}, {self.upper}]")

    @property
    def span(self) -> float:
        return self.upper - self.lower

    def normalise(self, value: float) -> float:
        """Position scaled to [0, 1] over the joint's range (the paper's error scale)."""
        return (value - self.lower) / self.span

    def denormalise(self, unit: float) -> float:
        return self.lower + unit * self.span


@dataclass(frozen=True)
class Clamp:
    """One value the HAL changed before sending, and why."""

    joint: str
    requested: float
    sent: float
    reason: Literal["limit", "max_step"]


@dataclass(frozen=True)
class CommandResult:
    """What a command asked for and what was actually sent after safety checks."""

    requested: dict[str, float]
    sent: dict[str, float]
    clamps: tuple[Clamp, ...] = ()

    @property
    def clamped(self) -> bool:
        return bool(self.clamps)


@dataclass(frozen=True)
class MoveResult:
    """Outcome of a blocking move: where the joints ended and whether they reached the goal."""

    command: CommandResult
    positions: dict[str, float]
    reached: bool
    elapsed_s: float


@dataclass(frozen=True)
class CameraModel:
    """Pinhole model of one rectified camera (the fields of a ROS camera_info, reduced)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same camera seen at another resolution (stage 1 lowers it)."""
        sx, sy = width / self.width, height / self.height
        return CameraModel(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, self.distortion)


@dataclass(frozen=True)
class StereoCameraModel:
    left: CameraModel
    right: CameraModel
    # Distance between the two optical centres (metres), right camera displaced along +x of the left.
    baseline: float


@dataclass(frozen=True)
class StereoFrame:
    """Both images of one capture, with the head joint state read closest to it."""

    left: np.ndarray  # H x W x 3, uint8, RGB
    right: np.ndarray
    stamp_left: float  # clock seconds
    stamp_right: float
    head: dict[str, float]  # pan, tilt (rad) at capture

    @property
    def resolution(self) -> tuple[int, int]:
        h, w = self.left.shape[:2]
        return w, h


@dataclass(frozen=True)
class TactileReading:
    """Touch of the gripper: ``contact`` is what the learner uses; ``force`` is backend-specific (N or load %)."""

    contact: bool
    force: float
    stamp: float


@dataclass(frozen=True)
class WheelOdometry:
    """Accumulated rotation (rad) and velocity (rad/s) of each driven wheel."""

    positions: dict[str, float]
    velocities: dict[str, float]
    stamp: float


@dataclass(frozen=True)
class Region:
    """An annular sector on the floor in the robot's base frame (x forward, y left), where toys go."""

    r_min: float
    r_max: float
    bearing_min: float = -0.6  # rad, 0 = straight ahead
    bearing_max: float = 0.6

    def __post_init__(self) -> None:
        if not 0 <= self.r_min < self.r_max:
            raise ValueError(f"region: need 0 <= r_min < r_max, got {self.r_min}, {self.r_max}")
        if not self.bearing_min < self.bearing_max:
            raise ValueError("region: bearing_min must be below bearing_max")


@dataclass
class SafetyCounters:
    """How often the HAL intervened; surfaced in reports so a clamp is never silent."""

    clamps: dict[str, int] = field(default_factory=dict)
    retries: int = 0
    deadman_stops: int = 0

    def count_clamps(self, clamps: tuple[Clamp, ...]) -> None:
        for c in clamps:
            self.clamps[c.joint] = self.clamps.get(c.joint, 0) + 1

    def as_dict(self) -> dict:
        return {"clamps": dict(self.clamps), "retries": self.retries, "deadman_stops": self.deadman_stops}
