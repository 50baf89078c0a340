"""The robot description every backend shares: joints with limits, the camera, the toy regions.

Loaded from the ``[robot]`` table of a robot TOML (see ``config/sim.toml``); backend-specific
tables (``[sim]``, ``[serial]``, ...) are read by the backend itself.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from robot_hal.configfile import bounds
from robot_hal.types import ARM_JOINTS, HEAD_JOINTS, WHEELS, CameraModel, JointSpec, Region, StereoCameraModel


@dataclass(frozen=True)
class CameraConfig:
    # Native resolution; stage 1 of the curriculum starts below it and rises to it.
    width: int = field(default=160, metadata=bounds(ge=16, le=4096))
    height: int = field(default=120, metadata=bounds(ge=16, le=4096))
    # Vertical field of view of the ideal pinhole (degrees); a calibration file overrides it on hardware.
    fov_deg: float = field(default=60.0, metadata=bounds(gt=1.0, lt=179.0))
    # Distance between the eyes (metres); ~6 cm like the paper's head.
    baseline: float = field(default=0.06, metadata=bounds(gt=0.0, le=1.0))

    def model(self) -> StereoCameraModel:
        """The ideal rectified pair: square pixels, principal point at the image centre."""
        f = (self.height / 2) / math.tan(math.radians(self.fov_deg) / 2)
        cam = CameraModel(self.width, self.height, f, f, (self.width - 1) / 2, (self.height - 1) / 2)
        return StereoCameraModel(cam, cam, self.baseline)


@dataclass(frozen=True)
class HandMarker:
    """A coloured ball on a short stalk on the side of the hand by the wrist, where both eyes see it
    past the upper arm at the poses before a grasp (docs/hardware.md says where to fix it). The robot learns its
    appearance from what moves when the hand moves; the colour here only says which of the moving
    colours it is."""

    # RGB 0..1: cyan keeps clear of the arm's blue, the fingers' red and every toy hue the sim draws.
    color: tuple[float, float, float] = field(default=(0.05, 0.85, 0.85), metadata=bounds(ge=0.0, le=1.0))
    radius: float = field(default=0.015, metadata=bounds(gt=0.0, le=0.1))
    # Centre in the hand frame (m): x from the wrist axis toward the fingers, y to the left finger's
    # side. On the back of the hand (-z) the upper arm hid it from the head in 12 of 12 grasps.
    position: tuple[float, float, float] = (0.02, 0.045, 0.0)


@dataclass(frozen=True)
class RobotDescription:
    name: str
    head: Mapping[str, JointSpec]
    arm: Mapping[str, JointSpec]
    wheels: Mapping[str, JointSpec]
    camera: CameraConfig = CameraConfig()
    regions: Mapping[str, Region] = field(default_factory=dict)
    # Wheels stop when no velocity command arrived for this long (seconds).
    deadman_s: float = field(default=0.2, metadata=bounds(gt=0.0, le=2.0))
    # Wheel radius and track (metres): odometry in SI, and what the sim model is built with.
    wheel_radius: float = field(default=0.04, metadata=bounds(gt=0.0))
    track: float = field(default=0.2, metadata=bounds(gt=0.0))
    # The hand marker, or None for a robot without one (its grasps stay open loop).
    marker: HandMarker | None = None

    def __post_init__(self) -> None:
        # The name becomes part of file names (e.g. <name>-servos.json beside the config): no paths.
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", self.name):
            raise ValueError(f"name: {self.name!r} is not a plain name (letters, digits, _ . -)")
        for group, expected in (("head", HEAD_JOINTS), ("arm", ARM_JOINTS), ("wheels", WHEELS)):
            got = tuple(getattr(self, group))
            if got != expected:
                raise ValueError(f"{group}: expected joints {', '.join(expected)} in that order, got {', '.join(got)}")
        missing = {"reach", "beyond_reach"} - set(self.regions)
        if missing:
            raise ValueError(f"regions: missing {', '.join(sorted(missing))}")

    def specs(self, group: str) -> list[JointSpec]:
        return list(getattr(self, group).values())
