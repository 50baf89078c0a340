"""What a real camera adds to the rendered image: sensor noise, exposure and white balance that
drift from frame to frame, and motion blur while the head turns.

TinyRenderer draws the same pixels for the same scene, so without this every look at a still toy
would be identical and nothing the learner measures about its looks (fixation jitter, a tracker's
innovations) would be real. Each eye is its own sensor with its own auto-exposure: the two images
of one capture get independent noise. The generator is seeded from the run's seed and kept in the
checkpoint, so a run stays reproducible.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from robot_hal import HEAD_JOINTS, StereoCameraModel

if TYPE_CHECKING:
    from backends.sim.world import World


class NoisyCamera:
    """One eye's lens and sensor: ``optical_blur_px`` the lens's blur (Gaussian std, pixels: a
    rendered edge is one pixel sharp, a real one is spread over two or three, so noise moves it),
    ``sensor_std`` per-pixel noise (8-bit levels), ``exposure_std`` and ``white_balance_std``
    per-frame gains (all of the image, and per channel), each a std.

    The pixel noise of a frame is a window at a random offset into a fixed pool of eight frames'
    worth of Gaussian noise: drawing 57,600 normals for every 160x120 frame cost 1.2 ms, as much
    again as the render; the window costs 0.06 ms and no frame repeats another's noise."""

    POOL_FRAMES = 8

    def __init__(self, optical_blur_px: float, sensor_std: float, exposure_std: float, white_balance_std: float,
                 rng: np.random.Generator, pool_seed: int | list[int] = 0, brightness: float = 1.0):
        self.optical_blur_px = optical_blur_px
        self.brightness = brightness
        self.sensor_std, self.exposure_std, self.white_balance_std = sensor_std, exposure_std, white_balance_std
        self.rng = rng  # per frame: the gains and where in the pool the noise is taken
        # The pool is drawn from its own seed, so it is the same whenever it is drawn (a resumed run
        # draws it at its first capture, later than the run it continues did).
        self.pool_seed = pool_seed
        self._pool: np.ndarray | None = None

    def _noise(self, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        if self._pool is None or self._pool.size < 2 * size:
            pool = np.random.default_rng(self.pool_seed).standard_normal(self.POOL_FRAMES * size, dtype=np.float32)
            self._pool = pool * np.float32(self.sensor_std)
        start = int(self.rng.integers(0, self._pool.size - size + 1))
        return self._pool[start:start + size].reshape(shape)

    def apply(self, rgb: np.ndarray, blur_px: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """``rgb`` (H x W x 3 uint8) as this camera would deliver it; ``blur_px`` is how far (u, v)
        the image moved during the exposure, in pixels."""
        if self.optical_blur_px:
            rgb = cv2.GaussianBlur(rgb, (0, 0), self.optical_blur_px)
        if np.hypot(*blur_px) >= 1.0:
            rgb = cv2.filter2D(rgb, -1, line_kernel(blur_px))
        exposure = self.brightness * (1.0 + self.rng.normal(0.0, self.exposure_std))
        gain = exposure * (1.0 + self.rng.normal(0.0, self.white_balance_std, 3))
        image = cv2.multiply(rgb.astype(np.float32), (*gain.tolist(), 0.0))
        if self.sensor_std:
            image = cv2.add(image, self._noise(image.shape))
        return np.clip(image + 0.5, 0, 255, out=image).astype(np.uint8)


def line_kernel(blur_px: tuple[float, float]) -> np.ndarray:
    """A normalised line of the blur's length and direction (an image moving uniformly while exposed)."""
    du, dv = blur_px
    size = int(np.ceil(max(abs(du), abs(dv)))) * 2 + 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    steps = max(2, int(np.ceil(np.hypot(du, dv))) * 2)
    for s in np.linspace(-0.5, 0.5, steps):
        kernel[int(round(c + s * dv)), int(round(c + s * du))] += 1.0
    return kernel / kernel.sum()


class NoisyStereo:
    """Both eyes' sensors on the head of ``world``: the blur comes from the head joints' velocities at
    the capture. One generator for both, apart from the caretaker's (toy placements stay the same
    whatever the cameras draw)."""

    def __init__(self, world: World, model: StereoCameraModel):
        cfg = world.config
        self.world, self.model = world, model
        self.rng = np.random.default_rng([world.seed, 1])
        self.eyes = [NoisyCamera(cfg.camera_optical_blur, cfg.camera_sensor_noise, cfg.camera_exposure_jitter,
                                 cfg.camera_white_balance_jitter, self.rng, [world.seed, 2, eye], cfg.camera_brightness)
                     for eye in range(2)]

    def apply(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        exposure = self.world.config.camera_exposure_s
        (_, w_pan), (_, w_tilt) = self.world.joint_states(HEAD_JOINTS)
        blur = (w_pan * exposure * self.model.left.fx, w_tilt * exposure * self.model.left.fy)
        return self.eyes[0].apply(left, blur), self.eyes[1].apply(right, blur)
