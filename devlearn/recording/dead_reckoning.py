"""Where the chassis is on the floor, from its own wheel odometry (the recording's ``world/chassis``):
what the robot itself could know, not the simulator's truth."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


class DeadReckoning:
    """A differential drive's planar pose ``(x, y, yaw)`` integrated from wheel angles ``m1`` (left)
    and ``m2`` (right), in rad, with the wheels' ``radius`` and ``track`` (their spacing, m)."""

    def __init__(self, radius: float, track: float):
        self.radius = float(radius)
        self.track = float(track)
        self.pose = np.zeros(3)
        self._last: tuple[float, float] | None = None

    def reset(self) -> None:
        """The chassis back at the origin (a new game's playground)."""
        self.pose = np.zeros(3)

    def update(self, positions: Mapping[str, float]) -> np.ndarray:
        left, right = float(positions["m1"]), float(positions["m2"])
        if self._last is not None:
            dl = (left - self._last[0]) * self.radius
            dr = (right - self._last[1]) * self.radius
            heading = self.pose[2] + (dr - dl) / (2 * self.track)  # the mid-step heading
            self.pose += [(dl + dr) / 2 * math.cos(heading), (dl + dr) / 2 * math.sin(heading), (dr - dl) / self.track]
        self._last = (left, right)
        return self.pose
