"""Recursive least squares, the online linear fit of the saccade and drive-shift models."""

from __future__ import annotations

import numpy as np


def rls_update(theta: np.ndarray, P: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """One recursive-least-squares step in place: the linear map ``theta`` (features x outputs) and
    its covariance ``P`` learn that features ``x`` gave outputs ``y``."""
    Px = P @ x
    gain = Px / (1.0 + x @ Px)
    theta += np.outer(gain, y - x @ theta)
    P -= np.outer(gain, Px)
