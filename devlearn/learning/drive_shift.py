"""Where a drive moves a fixated toy in visual space, learned from the robot's own random walks.

A drive turns the wheels by ``(m1, m2)``; the toy the eyes fixated before it is then at a new pan
and tilt, often outside the view. Every walk step whose toy is fixated before and after teaches
the model, so when a later step loses the toy the head can turn to where the model says it went
instead of scanning the whole workspace (wheel odometry as the control input of the look).

For a differential drive the chassis turns by ``(m2 - m1) r / track`` and advances by
``(m1 + m2) r / 2``; the turn shifts the toy's bearing by the same angle everywhere, the advance by
about ``s sin(pan) / range`` in pan and ``s cos(pan) / range`` in tilt, and ``1 / range`` grows
with the disparity. The model is linear in those products, so it needs neither the wheel radius,
the track nor the head's height: recursive least squares finds their coefficients.
"""

from __future__ import annotations

import numpy as np

from devlearn.learning.rls import LinearRLS


class DriveShiftModel(LinearRLS):
    """Wheel increments and the toy's visual position before -> the change of its (pan, tilt)."""

    n_features = 6
    # Walk steps it must have learned from before its predictions are used.
    min_updates = 6

    @staticmethod
    def features(P: np.ndarray, wheels: np.ndarray) -> np.ndarray:
        pan, tilt, disparity = P
        turn, advance = wheels[1] - wheels[0], wheels[0] + wheels[1]
        near = advance * disparity
        return np.array([turn, near * np.sin(pan), near * np.cos(pan), near * np.cos(pan) * tilt, near, advance])

    @property
    def ready(self) -> bool:
        return self.updates >= self.min_updates

    def predict(self, P: np.ndarray, wheels: np.ndarray) -> np.ndarray:
        """The toy's (pan, tilt) after a drive of ``wheels`` (rad) from visual position ``P`` (raw)."""
        return np.asarray(P[:2], dtype=float) + self.features(P, wheels) @ self.theta

    def learn(self, P_before: np.ndarray, wheels: np.ndarray, P_after: np.ndarray) -> None:
        self.update(self.features(P_before, wheels),
                    np.asarray(P_after[:2], dtype=float) - np.asarray(P_before[:2], dtype=float))
