"""Seeing the toy: colour detection, per-eye Kalman tracking and the visual-space coordinate.

Pixel coordinates follow OpenCV and :class:`robot_hal.CameraModel`: ``u`` to the right, ``v``
down, the centre of the top-left pixel at (0, 0). The learner never sees world coordinates; after
fixation the target is described by ``P = (pan, tilt, disparity)`` (see devlearn.perception).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import cv2
import numpy as np

if TYPE_CHECKING:
    from filterpy.kalman import KalmanFilter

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


class BallDetector:
    """Largest blob inside an HSV box (OpenCV hue 0-179), cleaned by morphological open/close.

    ``min_area_px`` is the smallest accepted blob at 160x120; at another resolution it scales with
    the pixel count (never below 2 px), so the same detector works from 20x15 to 640x480. The
    structuring element also scales (3x3 at 160x120), and is skipped when it would be one pixel,
    since opening a 20x15 image would erase a ball only two pixels wide. The centroid is the blob's
    first image moments; areas are pixel counts (a contour's polygon area is 0 for tiny blobs).
    """

    def __init__(
        self,
        hsv_low: tuple[int, int, int] = (20, 100, 100),
        hsv_high: tuple[int, int, int] = (35, 255, 255),
        min_area_px: float = 6.0,
        kernel_px: int = 3,
    ) -> None:
        if not all(lo <= hi for lo, hi in zip(hsv_low, hsv_high, strict=True)):
            raise ValueError(f"ball detector: hsv_low {hsv_low} must not exceed hsv_high {hsv_high}")
        if min_area_px <= 0:
            raise ValueError(f"ball detector: min_area_px must be positive, got {min_area_px}")
        self.hsv_low = np.array(hsv_low, np.uint8)
        self.hsv_high = np.array(hsv_high, np.uint8)
        self.min_area_px = float(min_area_px)
        self.kernel_px = int(kernel_px)

    def min_area_for(self, width: int, height: int) -> float:
        rw, rh = REFERENCE_RESOLUTION
        # Never a single pixel: one noisy pixel of the right hue is common on a green floor.
        return max(2.0, self.min_area_px * (width * height) / (rw * rh))

    def _kernel_for(self, width: int) -> int:
        k = int(round(self.kernel_px * width / REFERENCE_RESOLUTION[0]))
        return k if k % 2 else k + 1 if k > 1 else 1

    def mask(self, image_rgb: np.ndarray) -> np.ndarray:
        """Binary mask (uint8 0/255) of target-coloured pixels after open/close."""
        if image_rgb.ndim != 3 or image_rgb.shape[2] != 3 or image_rgb.dtype != np.uint8:
            raise ValueError(f"ball detector: need an H x W x 3 uint8 RGB image, got {image_rgb.shape} "
                             f"{image_rgb.dtype}")
        hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
        mask = cv2.inRange(hsv, self.hsv_low, self.hsv_high)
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


TrackStatus = Literal["none", "tracking", "predicting", "lost"]


@dataclass(frozen=True)
class TrackState:
    """One eye's estimate. ``status``: tracking (measured now), predicting (coasting through a short
    loss), lost (missed too many frames; the filter was reset), none (never seen)."""

    status: TrackStatus
    t: float
    u: float = math.nan
    v: float = math.nan
    vu: float = math.nan  # pixels per second
    vv: float = math.nan
    missed: int = 0
    sigma_px: float = math.nan  # standard deviation of the position estimate (pixels, mean of u and v)

    @property
    def valid(self) -> bool:
        return self.status in ("tracking", "predicting")

    @property
    def uv(self) -> tuple[float, float]:
        return self.u, self.v


class RetinaTracker:
    """Constant-velocity Kalman filter (filterpy) on one eye's retinal position, state [u, vu, v, vv].

    ``update(detection | None, t)`` predicts to time ``t`` (seconds, from the injected clock) and
    corrects with the detection if there is one; up to ``max_missed`` consecutive frames without a
    detection are bridged by prediction, after which the track is reported lost and reset.
    Call :meth:`reset` when the image geometry changes (a new resolution level, or a saccade that
    moves the target across the retina faster than the motion model expects).
    ``gate_sigma`` (optional) rejects a detection further than that many standard deviations from
    the prediction (counted as a miss).
    """

    def __init__(self, measurement_px: float = 1.0, accel_px_s2: float = 200.0, max_missed: int = 5,
                 gate_sigma: float | None = None, initial_speed_px_s: float = 100.0) -> None:
        if measurement_px <= 0 or accel_px_s2 <= 0 or initial_speed_px_s <= 0 or max_missed < 0:
            raise ValueError("retina tracker: measurement_px, accel_px_s2 and initial_speed_px_s must be "
                             "positive, max_missed >= 0")
        self.measurement_px = float(measurement_px)
        self.initial_speed = float(initial_speed_px_s)
        self.accel = float(accel_px_s2)
        self.max_missed = int(max_missed)
        self.gate_sigma = gate_sigma
        self.kf: KalmanFilter | None = None
        self.t: float | None = None
        self.missed = 0

    def reset(self) -> None:
        self.kf, self.t, self.missed = None, None, 0

    def _start(self, det: Detection, t: float) -> None:
        from filterpy.kalman import KalmanFilter  # 0.7 s of scipy imports: only when a track starts

        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([det.u, 0.0, det.v, 0.0])
        kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
        kf.R = np.eye(2) * self.measurement_px**2
        # Position known to one measurement; velocity unknown, of the order of initial_speed.
        m2, s2 = self.measurement_px**2, self.initial_speed**2
        kf.P = np.diag([m2, s2, m2, s2])
        self.kf, self.t, self.missed = kf, t, 0

    def _predict_to(self, t: float) -> None:
        dt = t - self.t
        if dt < 0:
            raise ValueError(f"retina tracker: time went backwards ({self.t} -> {t})")
        if dt > 0:
            from filterpy.common import Q_discrete_white_noise

            self.kf.F = np.array([[1.0, dt, 0, 0], [0, 1, 0, 0], [0, 0, 1, dt], [0, 0, 0, 1]])
            self.kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=self.accel**2, block_size=2)
            self.kf.predict()
        self.t = t

    def _state(self, status: TrackStatus, t: float) -> TrackState:
        x, p = self.kf.x, self.kf.P
        return TrackState(status, t, float(x[0]), float(x[2]), float(x[1]), float(x[3]), self.missed,
                          float(math.sqrt((p[0, 0] + p[2, 2]) / 2)))

    def update(self, detection: Detection | None, t: float) -> TrackState:
        if self.kf is None:
            if detection is None:
                return TrackState("none", t)
            self._start(detection, t)
            return self._state("tracking", t)
        self._predict_to(t)
        if detection is not None and self.gate_sigma is not None:
            s = self.kf.H @ self.kf.P @ self.kf.H.T + self.kf.R
            r = np.array([detection.u, detection.v]) - self.kf.H @ self.kf.x
            if float(r @ np.linalg.solve(s, r)) > self.gate_sigma**2:
                detection = None
        if detection is not None:
            self.kf.update(np.array([detection.u, detection.v]))
            self.missed = 0
            return self._state("tracking", t)
        self.missed += 1
        if self.missed > self.max_missed:
            self.reset()
            return TrackState("lost", t, missed=self.max_missed + 1)
        return self._state("predicting", t)


@dataclass(frozen=True)
class StereoTrackState:
    left: TrackState
    right: TrackState

    @property
    def valid(self) -> bool:
        return self.left.valid and self.right.valid


class StereoTracker:
    """One :class:`RetinaTracker` per eye, updated together."""

    def __init__(self, **tracker_options: float) -> None:
        self.left = RetinaTracker(**tracker_options)
        self.right = RetinaTracker(**tracker_options)

    def update(self, left: Detection | None, right: Detection | None, t: float) -> StereoTrackState:
        return StereoTrackState(self.left.update(left, t), self.right.update(right, t))

    def reset(self) -> None:
        self.left.reset()
        self.right.reset()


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


def draw_detections(image: np.ndarray, detections, color=(255, 0, 0)) -> np.ndarray:
    """A copy of an RGB image with each detection (or valid track state) drawn as a circle and cross.

    ``detections`` holds :class:`Detection`, :class:`TrackState` or None entries; track states are
    drawn in cyan, and coasting ones (``predicting``) with a thin line.
    """
    out = np.ascontiguousarray(image.copy())
    scale = max(1, out.shape[1] // 160)
    for d in detections:
        if d is None:
            continue
        if isinstance(d, TrackState):
            if not d.valid:
                continue
            centre, r, col = (d.u, d.v), 3 * scale, (0, 255, 255)
            thick = 1 if d.status == "predicting" else scale
        else:
            centre, r, col, thick = (d.u, d.v), max(1, d.radius), color, scale
        c = (int(round(centre[0])), int(round(centre[1])))
        cv2.circle(out, c, int(round(r)), col, thick)
        cv2.drawMarker(out, c, col, cv2.MARKER_CROSS, max(3, 2 * int(r)), 1)
    return out
