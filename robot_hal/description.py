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
