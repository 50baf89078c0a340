import math

import numpy as np
import pytest

from devlearn.perception.vision import (
    BallDetector,
    Detection,
    VisualSpace,
)

YELLOW = (240, 220, 30)


def scene(w, h, u, v, r, rng, background="grey", noise=8.0):
    """An RGB image: grey or green floor, a yellow disc at (u, v) of radius r (pixels), sensor noise."""
    bg = (110, 110, 110) if background == "grey" else (40, 120, 50)
    img = np.empty((h, w, 3), np.float64)
    img[:] = bg
    if r > 0:
        yy, xx = np.mgrid[0:h, 0:w]
        img[(xx - u) ** 2 + (yy - v) ** 2 <= r * r] = YELLOW
    img += rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("w,h", [(20, 15), (40, 30), (80, 60), (160, 120), (320, 240), (640, 480)])
@pytest.mark.parametrize("background", ["grey", "green"])
def test_detects_ball_at_every_resolution(w, h, background):
    rng = np.random.default_rng(w)
    det = BallDetector()
    for fu, fv in [(0.5, 0.5), (0.3, 0.7), (0.8, 0.2)]:
        u, v, r = fu * (w - 1), fv * (h - 1), max(1.6, 0.06 * w)
        d = det.detect(scene(w, h, u, v, r, rng, background))
        assert d is not None, (w, h, fu, fv)
        assert abs(d.u - u) < max(0.5, 0.1 * r) and abs(d.v - v) < max(0.5, 0.1 * r)
        assert d.image_size == (w, h)
        assert d.radius == pytest.approx(r, rel=0.3, abs=0.6)
        assert d.area == pytest.approx(math.pi * r * r, rel=0.35, abs=3)


def test_no_ball_no_detection_and_noise_speckles_rejected():
    rng = np.random.default_rng(1)
    det = BallDetector()
    for w, h in [(20, 15), (160, 120), (640, 480)]:
        assert det.detect(scene(w, h, 0, 0, 0, rng, "green", noise=20)) is None
    img = scene(160, 120, 0, 0, 0, rng)
    img[10, 10] = YELLOW  # one stray yellow pixel is not a ball
    img[50:52, 80] = YELLOW
    assert det.detect(img) is None


def test_largest_blob_wins_and_min_area_scales():
    rng = np.random.default_rng(2)
    img = scene(160, 120, 40, 60, 4, rng)
    yy, xx = np.mgrid[0:120, 0:160]
    img[(xx - 120) ** 2 + (yy - 50) ** 2 <= 9 * 9] = YELLOW
    d = BallDetector().detect(img)
    assert abs(d.u - 120) < 0.5 and abs(d.v - 50) < 0.5
    det = BallDetector(min_area_px=6)
    assert det.min_area_for(160, 120) == 6 and det.min_area_for(640, 480) == 96
    assert det.min_area_for(20, 15) == 2
    with pytest.raises(ValueError, match="uint8 RGB"):
        det.detect(np.zeros((10, 10), np.uint8))


def test_hsv_box_is_respected():
    rng = np.random.default_rng(3)
    img = scene(160, 120, 80, 60, 8, rng)
    red_only = BallDetector(hsv_low=(0, 100, 100), hsv_high=(10, 255, 255))
    assert red_only.detect(img) is None
    assert BallDetector().detect(img) is not None


def _det(u, v):
    return Detection(u, v, 3.0, 28.0, (160, 120))


def test_visual_space_normaliser():
    vs = VisualSpace((-1.2, 1.2), (-1.2, 0.4), (0.05, 0.4))
    np.testing.assert_allclose(vs.normalise([0.0, -0.4, 0.225]), [0.5, 0.5, 0.5])
    batch = np.array([[-1.2, -1.2, 0.05], [1.2, 0.4, 0.4]])
    np.testing.assert_allclose(vs.normalise(batch), [[0, 0, 0], [1, 1, 1]])
    assert vs.normalise([2.0, 0, 0.1])[0] > 1  # outside the range is allowed: the ranges only scale
    with pytest.raises(ValueError, match="disparity range"):
        VisualSpace((-1, 1), (-1, 1), (0.3, 0.3))
