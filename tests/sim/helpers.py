"""Read-only helpers shared by the sim tests."""

from __future__ import annotations

import colorsys
import dataclasses
from pathlib import Path

import cv2
import numpy as np

from backends.sim import SimRobot
from backends.sim.config import load_config
from devlearn.perception.appearance import ToyAppearance
from devlearn.perception.vision import BallDetector

IDEAL_CAMERAS = {"camera_optical_blur": 0.0, "camera_sensor_noise": 0.0, "camera_exposure_jitter": 0.0,
                 "camera_white_balance_jitter": 0.0, "camera_exposure_s": 0.0}
# Yellow toys only, whatever the seed, and no distractor: renderer tests count the yellow they see.
YELLOW_TOYS = {"toy_color_seeded": False, "distractor": False}


def ideal_robot(config: Path | None = None, seed: int = 0) -> SimRobot:
    """A sim robot whose cameras deliver the renderer's pixels as drawn: for tests of what the
    renderer draws where (the camera model, the floor, the board), not of what a camera adds."""
    loaded = load_config(config)
    description, sim, path = loaded.description, loaded.sim, loaded.source
    return SimRobot(description, dataclasses.replace(sim, **IDEAL_CAMERAS, **YELLOW_TOYS), seed=seed, source=path)


def toy_detector(toy_rgb) -> BallDetector:
    """A detector of the toys' true colour (a world's ``toy_color``): +-8 hue units, like the yellow box."""
    return BallDetector(colour=ToyAppearance(colorsys.rgb_to_hsv(*toy_rgb)[0] * 180, 8 / 3, 100, 50))


def toy_pixels(image: np.ndarray, toy_rgb) -> np.ndarray:
    """(x, y) of the pixels of the toys' true colour."""
    mask = toy_detector(toy_rgb).colour.mask(cv2.cvtColor(image, cv2.COLOR_RGB2HSV))
    ys, xs = np.nonzero(mask)
    return np.column_stack((xs, ys))


def yellow_mask(image: np.ndarray) -> np.ndarray:
    """Pixels a plain colour threshold calls yellow (the toys; nothing else in the scene is)."""
    r, g, b = (image[:, :, i].astype(int) for i in range(3))
    return (r > 150) & (g > 120) & (b < 80) & (r - b > 120)


def project(pose: np.ndarray, model, point) -> tuple[float, float, float]:
    """Pixel (u, v) and depth of a base-frame point in a camera of 4x4 ``pose`` (OpenCV axes)."""
    x, y, z, _ = np.linalg.inv(pose) @ np.r_[np.asarray(point, dtype=float), 1.0]
    return model.fx * x / z + model.cx, model.fy * y / z + model.cy, z
