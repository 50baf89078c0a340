"""The sim's cameras add what a real camera does: noise that differs per look, per seed and per eye,
reproducible from the seed and the checkpoint, blur while the head turns; and a toy's centroid then
jitters less, in image widths, the higher the resolution."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from backends.sim import SimRobot
from backends.sim.camera_noise import NoisyCamera

from .helpers import ideal_robot, toy_detector


@pytest.fixture
def noisy(robot):
    """The module's robot (conftest), with the shipped config's noisy cameras."""
    return robot


def floor_patch(image: np.ndarray) -> np.ndarray:
    return image[-20:, 40:120].astype(float)  # the floor in front of the robot, nothing else


def test_two_looks_at_a_still_scene_differ_by_the_configured_sensor_noise(noisy):
    a, b = noisy.head.capture(), noisy.head.capture()
    d = floor_patch(a.left) - floor_patch(b.left)
    d -= d.mean(axis=(0, 1))  # each frame's exposure and white balance: a gain per channel
    # Two frames of independent noise of std 3 differ by std 3 * sqrt(2) = 4.2.
    assert 3.4 < d.std() < 5.0
    assert not np.array_equal(a.left, a.right[:, ::-1])  # each eye its own sensor
    assert noisy.config.camera_sensor_noise == 3.0


def test_ideal_cameras_deliver_the_render_unchanged():
    with ideal_robot() as bot:
        bot.go_home()
        assert np.array_equal(bot.head.capture().left, bot.head.capture().left)


def test_the_same_seed_gives_the_same_images_and_another_seed_others():
    frames = []
    for seed in (5, 5, 6):
        with SimRobot.from_config(seed=seed) as bot:
            frames.append(bot.head.capture().left)
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])


def test_a_checkpointed_world_state_restores_the_cameras_noise(noisy):
    state = noisy.world_state()
    assert "camera_rng" in state
    noisy.restart_world(state)
    first = noisy.head.capture().left
    noisy.restart_world(state)
    assert np.array_equal(noisy.head.capture().left, first)
    assert not np.array_equal(noisy.head.capture().left, first)  # the generator went on
    with pytest.raises(KeyError):  # a state without it (an older checkpoint) is refused
        noisy.restart_world({k: v for k, v in state.items() if k != "camera_rng"})
    noisy.go_home()


def edge_width(row: np.ndarray) -> int:
    """Pixels of a row between 10 % and 90 % of a dark-to-light step."""
    lo, hi = row.min(), row.max()
    return int(((row > lo + 0.1 * (hi - lo)) & (row < lo + 0.9 * (hi - lo))).sum())


def test_a_turning_head_blurs_the_image_along_the_turn():
    image = np.zeros((40, 40, 3), np.uint8)
    image[:, 20:] = 200  # a vertical edge
    image[20:, :] = 200  # and a horizontal one
    camera = NoisyCamera(0.0, 0.0, 0.0, 0.0, np.random.default_rng(0))
    still, panning = camera.apply(image), camera.apply(image, blur_px=(8.0, 0.0))
    assert edge_width(still[5, :, 0].astype(float)) == 0
    assert edge_width(panning[5, :, 0].astype(float)) >= 6  # smeared across u...
    assert edge_width(panning[5:35, 5, 0].astype(float)) == 0  # ...but not across v


def test_a_toys_centroid_jitters_more_in_image_widths_at_the_lowest_resolution(noisy):
    """What stage 1 measures: a still toy looked at 30 times, at 8 places in reach. The jitter is
    real (the render alone gives none) and small: a few ten-thousandths of the image width. At 40x30
    it is largest; 80x60 and 160x120 are close, and 80x60 jitters less at most places (measured over
    4 seeds), so only the lowest and the native level are compared."""
    detector = toy_detector(noisy.world.toy_color)
    jitter = {40: [], 80: [], 160: []}
    for _ in range(8):
        noisy.playground.reset()
        noisy.playground.scatter(1, noisy.playground.regions["reach"])
        noisy.clock.sleep(0.3)
        frames = [noisy.head.capture().left for _ in range(30)]
        for width, height in ((40, 30), (80, 60), (160, 120)):
            found = [detector.detect(cv2.resize(f, (width, height), interpolation=cv2.INTER_AREA)) for f in frames]
            assert all(d is not None for d in found), f"the toy was lost at {width}x{height}"
            jitter[width].append(np.array([(d.u, d.v) for d in found]).std(axis=0).mean() / width)
    noisy.playground.reset()
    mean = {width: float(np.mean(values)) for width, values in jitter.items()}
    assert 0 < mean[160] < 0.002
    assert mean[40] > mean[160]
