import math

import cv2
import numpy as np
import pytest

from devlearn.vision import (
    BallDetector,
    Detection,
    RetinaTracker,
    StereoTracker,
    TrackState,
    VisualSpace,
    draw_detections,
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


def test_tracker_follows_constant_velocity_and_bridges_occlusion():
    rng = np.random.default_rng(4)
    trk = RetinaTracker(measurement_px=0.5, accel_px_s2=20.0, max_missed=4)
    assert trk.update(None, 0.0).status == "none"
    dt, vu, vv = 0.05, 40.0, -20.0
    states = []
    for k in range(40):
        t = k * dt
        u, v = 20 + vu * t, 90 + vv * t
        occluded = 20 <= k < 24  # four frames behind an occluder
        meas = None if occluded else _det(u + rng.normal(0, 0.5), v + rng.normal(0, 0.5))
        s = trk.update(meas, t)
        states.append((s, u, v))
    for k in range(20, 24):
        s, u, v = states[k]
        assert s.status == "predicting" and s.missed == k - 19
        assert abs(s.u - u) < 2.0 and abs(s.v - v) < 2.0  # coasting keeps the ball close
    s, u, v = states[-1]
    assert s.status == "tracking" and s.valid
    assert s.vu == pytest.approx(vu, abs=5) and s.vv == pytest.approx(vv, abs=5)
    assert abs(s.u - u) < 1.0
    # Uncertainty grows while coasting and shrinks again once measured.
    assert states[23][0].sigma_px > states[19][0].sigma_px > states[-1][0].sigma_px * 0.5


def test_tracker_reports_lost_after_too_many_misses_then_restarts():
    trk = RetinaTracker(max_missed=2)
    trk.update(_det(10, 10), 0.0)
    assert [trk.update(None, t).status for t in (0.1, 0.2, 0.3)] == ["predicting", "predicting", "lost"]
    assert trk.update(None, 0.4).status == "none"
    s = trk.update(_det(100, 50), 0.5)
    assert s.status == "tracking" and s.uv == (100, 50)
    with pytest.raises(ValueError, match="backwards"):
        trk.update(_det(100, 50), 0.1)


def test_gate_rejects_a_far_jump():
    trk = RetinaTracker(gate_sigma=5.0)
    for k in range(5):
        trk.update(_det(50, 50), k * 0.05)
    assert trk.update(_det(150, 10), 0.25).status == "predicting"
    assert trk.update(_det(50.5, 50), 0.30).status == "tracking"


def test_stereo_tracker_on_synthetic_images_through_occlusion():
    rng = np.random.default_rng(5)
    det, st = BallDetector(), StereoTracker(max_missed=3)
    for k in range(30):
        t = k / 30
        u = 40 + 60 * t
        occl = 10 <= k < 13
        left = scene(160, 120, u, 60, 6, rng) if not occl else scene(160, 120, 0, 0, 0, rng)
        right = scene(160, 120, u - 8, 60, 6, rng)
        s = st.update(det.detect(left), det.detect(right), t)
        assert s.valid  # continuity: the left eye coasts through the three occluded frames
        assert abs(s.left.u - u) < 2.5 and abs(s.right.u - (u - 8)) < 1.5
        if occl:
            assert s.left.status == "predicting" and s.right.status == "tracking"


def test_visual_space_normaliser():
    vs = VisualSpace((-1.2, 1.2), (-1.2, 0.4), (0.05, 0.4))
    np.testing.assert_allclose(vs.normalise([0.0, -0.4, 0.225]), [0.5, 0.5, 0.5])
    batch = np.array([[-1.2, -1.2, 0.05], [1.2, 0.4, 0.4]])
    np.testing.assert_allclose(vs.normalise(batch), [[0, 0, 0], [1, 1, 1]])
    assert vs.normalise([2.0, 0, 0.1])[0] > 1  # outside the range is allowed: the ranges only scale
    with pytest.raises(ValueError, match="disparity range"):
        VisualSpace((-1, 1), (-1, 1), (0.3, 0.3))


def test_draw_detections_marks_the_image_and_keeps_the_input():
    rng = np.random.default_rng(6)
    img = scene(160, 120, 80, 60, 6, rng)
    before = img.copy()
    d = BallDetector().detect(img)
    ts = TrackState("predicting", 0.0, 30.0, 30.0, 0.0, 0.0, 1, 1.0)
    out = draw_detections(img, [d, None, ts])
    np.testing.assert_array_equal(img, before)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.any(out != img)
    assert tuple(out[30, 30]) == (0, 255, 255)  # the track's cross centre
    assert cv2.countNonZero(cv2.inRange(out, (250, 0, 0), (255, 5, 5))) > 10  # detection circle in red
