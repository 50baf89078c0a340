"""Recursive least squares, the online linear fit of the saccade and drive-shift models."""

from __future__ import annotations

import numpy as np


class LinearRLS:
    """A linear map from ``n_features`` features to two outputs, fitted online; its state is what a
    checkpoint keeps."""

    n_features = 0

    def __init__(self, prior: float = 100.0):
        self.theta = np.zeros((self.n_features, 2))
        self.P = np.eye(self.n_features) * prior  # initial covariance: how little the fit assumes
        self.updates = 0

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """One recursive-least-squares step: features ``x`` gave outputs ``y``."""
        Px = self.P @ x
        gain = Px / (1.0 + x @ Px)
        self.theta += np.outer(gain, y - x @ self.theta)
        self.P -= np.outer(gain, Px)
        self.updates += 1

    def state_dict(self) -> dict:
        return {"theta": self.theta.tolist(), "P": self.P.tolist(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.theta = np.asarray(state["theta"], dtype=float)
        self.P = np.asarray(state["P"], dtype=float)
        self.updates = int(state["updates"])
