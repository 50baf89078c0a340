"""Seeing the toy: colour detection and the visual-space coordinate (tracking: devlearn.perception.tracking).

Pixel coordinates follow OpenCV and :class:`robot_hal.CameraModel`: ``u`` to the right, ``v``
down, the centre of the top-left pixel at (0, 0). The learner never sees world coordinates; after
fixation the target is described by ``P = (pan, tilt, disparity)`` (see devlearn.perception.look).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

# The resolution at which ``min_area_px`` is given; other resolutions scale it by pixel count.
REFERENCE_RESOLUTION = (160, 120)


@dataclass(frozen=True)
class Detection:
    """A blob of target colour: centroid (pixels), equivalent radius (pixels), area (pixels)."""

    u: float
    v: float
    radius: float
    area: float
    image_size: tuple[int, int]  # (width, height) of the image it was found in

    def normalised(self) -> tuple[float, float]:
        """Centroid divided by the image size, in [0, 1)."""
        w, h = self.image_size
        return self.u / w, self.v / h


@dataclass(frozen=True)
class HsvWindow:
    """A configured colour: an HSV box (OpenCV hue 0-179)."""

    low: tuple[int, int, int]
    high: tuple[int, int, int]

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        return cv2.inRange(hsv, np.array(self.low, np.uint8), np.array(self.high, np.uint8))


class BallDetector:
    """Largest blob of the toy's colour (an HSV box, or any ``colour`` with a ``mask(hsv)``, such as
    the learned devlearn.perception.appearance.ToyAppearance), cleaned by morphological open/close.

    ``min_area_px`` is the smallest accepted blob at 160x120; at another resolution it scales with
    the pixel count (never below 2 px), so the same detector works from 20x15 to 640x480. The
    structuring element also scales (3x3 at 160x120, rounded down), and is skipped below 2 pixels
    (under 107 px wide): opening a 20x15 image would erase a ball only two pixels wide, and at 80x60
    it erased a noisy camera's toy in 31 of 150 looks (measured over 5 placements). The centroid is the blob's
    first image moments; areas are pixel counts (a contour's polygon area is 0 for tiny blobs).
    """

    def __init__(
        self,
        hsv_low: tuple[int, int, int] = (20, 100, 100),
        hsv_high: tuple[int, int, int] = (35, 255, 255),
        min_area_px: float = 6.0,
        kernel_px: int = 3,
        colour=None,
    ) -> None:
        if not all(lo <= hi for lo, hi in zip(hsv_low, hsv_high, strict=True)):
            raise ValueError(f"ball detector: hsv_low {hsv_low} must not exceed hsv_high {hsv_high}")
        if min_area_px <= 0:
            raise ValueError(f"ball detector: min_area_px must be positive, got {min_area_px}")
        self.colour = colour if colour is not None else HsvWindow(tuple(hsv_low), tuple(hsv_high))
        self.min_area_px = float(min_area_px)
        self.kernel_px = int(kernel_px)

    def min_area_for(self, width: int, height: int) -> float:
        rw, rh = REFERENCE_RESOLUTION
        # Never a single pixel: one noisy pixel of the right hue is common on a green floor.
        return max(2.0, self.min_area_px * (width * height) / (rw * rh))

    def _kernel_for(self, width: int) -> int:
        k = int(self.kernel_px * width // REFERENCE_RESOLUTION[0])
        return k if k % 2 else k + 1 if k > 1 else 1

    def mask(self, image_rgb: np.ndarray) -> np.ndarray:
        """Binary mask (uint8 0/255) of target-coloured pixels after open/close."""
        if image_rgb.ndim != 3 or image_rgb.shape[2] != 3 or image_rgb.dtype != np.uint8:
            raise ValueError(f"ball detector: need an H x W x 3 uint8 RGB image, got {image_rgb.shape} "
                             f"{image_rgb.dtype}")
        mask = self.colour.mask(cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV))
        k = self._kernel_for(image_rgb.shape[1])
        if k > 1:
            se = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, se)
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, se)
        return mask

    def detect(self, image_rgb: np.ndarray) -> Detection | None:
        """The largest target-coloured blob, or None if none reaches the minimum area."""
        mask = self.mask(image_rgb)
        h, w = mask.shape
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = float(stats[best, cv2.CC_STAT_AREA])
        if area < self.min_area_for(w, h):
            return None
        x0, y0 = stats[best, cv2.CC_STAT_LEFT], stats[best, cv2.CC_STAT_TOP]
        bw, bh = stats[best, cv2.CC_STAT_WIDTH], stats[best, cv2.CC_STAT_HEIGHT]
        roi = (labels[y0:y0 + bh, x0:x0 + bw] == best).astype(np.uint8)
        m = cv2.moments(roi, binaryImage=True)
        u, v = x0 + m["m10"] / m["m00"], y0 + m["m01"] / m["m00"]
        return Detection(float(u), float(v), math.sqrt(area / math.pi), area, (w, h))


@dataclass(frozen=True)
class VisualSpace:
    """Maps ``P`` to [0, 1]^3 from the configured ranges (profile ``vision.*_range``)."""

    pan_range: tuple[float, float]
    tilt_range: tuple[float, float]
    disparity_range: tuple[float, float]

    def __post_init__(self) -> None:
        for name, (lo, hi) in (("pan", self.pan_range), ("tilt", self.tilt_range),
                               ("disparity", self.disparity_range)):
            if not lo < hi:
                raise ValueError(f"visual space: {name} range needs lower < upper, got ({lo}, {hi})")

    @property
    def _lo(self) -> np.ndarray:
        return np.array([self.pan_range[0], self.tilt_range[0], self.disparity_range[0]])

    @property
    def _span(self) -> np.ndarray:
        return np.array([self.pan_range[1], self.tilt_range[1], self.disparity_range[1]]) - self._lo

    def normalise(self, P: np.ndarray) -> np.ndarray:
        """``P`` (3,) or (N, 3) to the unit cube (values outside the ranges fall outside it)."""
        return (np.asarray(P, dtype=float) - self._lo) / self._span

    def denormalise(self, unit: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`normalise`."""
        return np.asarray(unit, dtype=float) * self._span + self._lo
