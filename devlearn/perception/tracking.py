"""Tracking the toy's retinal position through eye moves: a Kalman filter (filterpy) whose control
input is the retinal shift the saccade model expects a move to cause.

The toy is still in the world while the robot looks at it, so between looks only the robot's own
moves shift it on the retina. The filter's state is both eyes' retinal offsets (angles, as
:mod:`devlearn.perception.look` defines them); a move adds its predicted shift to both, with an
uncertainty that grows with the move (the model's error is a fraction of what it predicts); a look
corrects each eye that saw the toy. A look further from the prediction than the gate is rejected
and counted; a look that finds nothing leaves the prediction standing (the track coasts), so a toy
briefly hidden by the hand is still saccaded to.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from filterpy.kalman import KalmanFilter

# Before the first look an eye that did not see the toy is only known to look at about the same
# place as the other: the eyes' offsets differ by the disparity, up to ~0.15 rad here.
UNSEEN_STD_RAD = 0.2


@dataclass
class TrackStats:
    """What the eyes did over a run: every ``look`` (a stereo capture) and ``fixations`` begun and
    ``failed``, with or without the filter; and the filter's own: detections it ``rejected``
    (outside the gate), looks it ``coasted`` through (the toy seen by neither eye), fixations that
    succeeded after coasting (``recovered``) and fixations given up because the track was lost
    (``lost``, also counted in ``failed``)."""

    looks: int = 0
    fixations: int = 0
    failed: int = 0
    rejected: int = 0
    coasted: int = 0
    recovered: int = 0
    lost: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def since(self, before: dict[str, int]) -> dict[str, int]:
        """The counts since ``before`` (an earlier :meth:`as_dict`)."""
        return {k: v - before[k] for k, v in self.as_dict().items()}


class ToyTrack:
    """The filter of one fixation. ``measurement_rad``: std of one look's offset (stage 1 measures
    it); ``shift_error``: std of a move's predicted shift, as a fraction of it, plus ``shift_floor_rad``;
    ``gate_sigma``: a detection further than this many standard deviations is rejected."""

    def __init__(self, measurement_rad: float, shift_error: float, shift_floor_rad: float, gate_sigma: float):
        self.measurement_rad = measurement_rad
        self.shift_error = shift_error
        self.shift_floor_rad = shift_floor_rad
        self.gate_sigma = gate_sigma
        self.kf: KalmanFilter | None = None

    def start(self, offsets: list[np.ndarray | None]) -> int:
        """A new track from one look's per-eye offsets (None: that eye did not see the toy); returns
        how many eyes it starts from (0: none saw the toy, and there is no track)."""
        from filterpy.kalman import KalmanFilter  # scipy's imports take 0.7 s: only once tracking starts

        known = [o for o in offsets if o is not None]
        if not known:
            self.kf = None
            return 0
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.concatenate([o if o is not None else known[0] for o in offsets])
        stds = [self.measurement_rad if o is not None else UNSEEN_STD_RAD for o in offsets]
        kf.P = np.diag(np.repeat(np.square(stds), 2))
        kf.F = np.eye(4)
        kf.R = np.eye(2) * self.measurement_rad**2
        self.kf = kf
        return len(known)

    def predict(self, shift: np.ndarray) -> None:
        """The robot moved its eyes: both offsets move by ``shift`` (rad), give or take its error."""
        shift = np.asarray(shift, dtype=float)
        std = self.shift_floor_rad + self.shift_error * float(np.linalg.norm(shift))
        self.kf.predict(u=np.tile(shift, 2), B=np.eye(4), Q=np.eye(4) * std**2)

    def update(self, offsets: list[np.ndarray | None]) -> tuple[int, int]:
        """Correct with a look's per-eye offsets; returns how many eyes' detections were taken and
        how many were rejected."""
        taken, rejected = 0, 0
        for eye, z in enumerate(offsets):
            if z is None:
                continue
            H = np.zeros((2, 4))
            H[0, 2 * eye], H[1, 2 * eye + 1] = 1.0, 1.0
            residual = z - H @ self.kf.x
            S = H @ self.kf.P @ H.T + self.kf.R
            if float(residual @ np.linalg.solve(S, residual)) > self.gate_sigma**2:
                rejected += 1
                continue
            self.kf.update(z, H=H)
            taken += 1
        return taken, rejected

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Both eyes' estimated offsets (rad)."""
        return self.kf.x[:2].copy(), self.kf.x[2:].copy()

    @property
    def offset(self) -> np.ndarray:
        """The cyclopean offset: the mean of both eyes' (as a look's)."""
        left, right = self.offsets()
        return (left + right) / 2

    @property
    def std_rad(self) -> float:
        """Standard deviation of the cyclopean offset's estimate (rad, mean over its two axes)."""
        P = self.kf.P
        var = [(P[i, i] + P[i + 2, i + 2] + 2 * P[i, i + 2]) / 4 for i in (0, 1)]
        return float(np.sqrt(np.mean(var)))
