"""Stereo calibration recovers a known rig from rendered chessboard pairs, and says which pairs it refused."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from calibration.board import Chessboard, find_corners, match_order, squares_beyond
from calibration.stereo import (
    CalibrationError,
    calibrate,
    calibrate_folders,
    coverage,
    detect,
    pair_images,
    rectify_images,
)
from calibration.synthetic import StereoRig
from robot_hal import ConfigError
from robot_hal.camera_info import rectification_maps

# The same set-up as conftest.py renders.
BOARD = Chessboard(9, 6, 0.03)
RIG = StereoRig()
POSES = 15


def test_recovers_focal_lengths_baseline_and_distortion(calibrated):
    r = calibrated
    assert r.image_size == (640, 480)
    assert len(r.used) == POSES and not r.rejected
    for cam, truth in ((r.left, RIG.left), (r.right, RIG.right)):
        assert cam.fx == pytest.approx(truth.fx, rel=0.01)
        assert cam.fy == pytest.approx(truth.fy, rel=0.01)
        assert cam.K[0, 2] == pytest.approx(truth.cx, abs=3.0)
        assert cam.K[1, 2] == pytest.approx(truth.cy, abs=3.0)
        assert cam.D[0] == pytest.approx(truth.distortion[0], abs=0.01)
        assert cam.rms < 0.5
    assert r.baseline == pytest.approx(RIG.baseline, rel=0.02)
    assert r.rms < 0.5
    # The rotation between the cameras comes back too (the toe-in is about 0.013 rad).
    rot_error = cv2.Rodrigues(r.R @ RIG.R.T)[0]
    assert np.linalg.norm(rot_error) < 5e-3  # about 1-2 mrad measured
    # Rectified: the same corner lands on the same row in both images.
    assert r.epipolar_error < 0.5


def test_rectified_model_carries_the_baseline(calibrated):
    model = calibrated.stereo_model()
    assert model.baseline == pytest.approx(calibrated.baseline, rel=1e-9)
    assert model.left.fx == model.right.fx == calibrated.rectified_focal
    assert model.left.cx == model.right.cx  # zero disparity at infinity
    left, right = calibrated.camera_infos()
    assert right.P[3] == pytest.approx(-right.P[0] * calibrated.baseline)
    assert left.P[3] == 0.0


def test_rectified_images_align_rows(calibrated, rendered):
    name = calibrated.used[0]
    left = cv2.imread(str(rendered[0] / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(rendered[1] / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    rl, rr = rectify_images(calibrated, left, right)
    (cl, _), (cr, _) = find_corners(rl, BOARD), find_corners(rr, BOARD)
    cr = match_order(cl, cr)
    rows = np.abs(cl[:, 0, 1] - cr[:, 0, 1])
    assert rows.mean() < 0.5
    assert np.all(cl[:, 0, 0] > cr[:, 0, 0])  # positive disparity: the right camera sits at +x
    # A backend holding only the written camera_info files rectifies the same way.
    info_l, info_r = calibrated.camera_infos()
    assert np.array_equal(cv2.remap(left, *rectification_maps(info_l), cv2.INTER_LINEAR), rl)
    assert np.array_equal(cv2.remap(right, *rectification_maps(info_r), cv2.INTER_LINEAR), rr)


def test_rejected_pairs_are_named_with_the_reason(rendered, tmp_path):
    left_src, right_src = rendered
    left, right = tmp_path / "L", tmp_path / "R"
    left.mkdir()
    right.mkdir()
    for i in range(9):
        shutil.copy(left_src / f"pair_{i:03d}.png", left / f"left_{i:02d}.png")
        shutil.copy(right_src / f"pair_{i:03d}.png", right / f"right_{i:02d}.png")
    blank = np.full((480, 640), 128, np.uint8)
    cv2.imwrite(str(left / "left_20.png"), cv2.imread(str(left_src / "pair_009.png")))
    cv2.imwrite(str(right / "right_20.png"), blank)
    cv2.imwrite(str(left / "left_21.png"), cv2.imread(str(left_src / "pair_010.png")))
    small = cv2.resize(cv2.imread(str(right_src / "pair_010.png")), (320, 240))
    cv2.imwrite(str(right / "right_21.png"), small)
    cv2.imwrite(str(left / "left_22.png"), blank)
    for src, dst in ((left_src, left / "left_23.png"), (right_src, right / "right_23.png")):
        cv2.imwrite(str(dst), cv2.resize(cv2.imread(str(src / "pair_011.png")), (320, 240)))
    (right / "right_24.png").write_bytes(b"not a png")
    cv2.imwrite(str(left / "left_24.png"), blank)
    (left / "notes.txt").write_text("not an image")

    result = calibrate_folders(left, right, BOARD)
    reasons = {r.name: r.reason for r in result.rejected}
    assert reasons["left_20"] == "board 9x6 not found in right"
    assert reasons["left_21"].startswith("image size mismatch: left 640x480, right 320x240")
    assert reasons["left_22.png"].startswith("no matching image in")
    assert reasons["left_23"] == "image size 320x240 differs from the others (640x480)"
    assert reasons["left_24"] == "cannot read the right image"
    assert len(result.used) == 9
    assert any("left_20" in w for w in result.warnings)


def test_a_pair_whose_board_moved_is_rejected(calibrated):
    detections = list(calibrated.detections)
    moved = detections[3]
    shifted = moved.right + np.float32([0.0, 4.0])  # board moved 4 px between the two shots
    detections[3] = type(moved)(moved.pair, moved.left, shifted)
    result = calibrate(detections, BOARD, calibrated.image_size)
    assert moved.pair.name not in result.used
    assert any(r.name == moved.pair.name and "reprojection error" in r.reason for r in result.rejected)
    assert result.rms < 0.5


def test_poor_coverage_is_warned(calibrated):
    w, h = calibrated.image_size
    centre = np.array([w / 2, h / 2])
    by_centrality = sorted(calibrated.detections,
                           key=lambda d: np.linalg.norm(d.left.mean(axis=(0, 1)) - centre))
    result = calibrate(by_centrality[:8], BOARD, calibrated.image_size)
    assert result.left.coverage < 0.5
    assert any(w.startswith("left camera: the boards cover") for w in result.warnings)
    assert not any("cover" in w for w in calibrated.warnings)


def test_coverage_of_one_central_board():
    corners = np.array([[230, 170], [410, 170], [410, 310], [230, 310]], np.float32).reshape(-1, 1, 2)
    frac, empty = coverage([corners], (640, 480))
    assert frac == pytest.approx(180 * 140 / (640 * 480), rel=0.05)
    assert len(empty) == 8 and "centre" not in empty and "top-left" in empty


def test_a_sub_grid_of_a_larger_board_is_refused(rendered):
    gray = cv2.imread(str(rendered[0] / "pair_000.png"), cv2.IMREAD_GRAYSCALE)
    corners, note = find_corners(gray, BOARD)
    assert corners is not None and note is None
    assert squares_beyond(gray, corners, BOARD) is None
    grid = corners.reshape(BOARD.rows, BOARD.cols, 2)
    smaller = Chessboard(8, 6, 0.03)
    without_last_column = grid[:, :-1].reshape(-1, 1, 2)
    without_first_column = grid[:, 1:].reshape(-1, 1, 2)
    assert squares_beyond(gray, without_last_column, smaller) == "right"
    assert squares_beyond(gray, without_first_column, smaller) == "left"
    without_bottom_row = grid[:-1].reshape(-1, 1, 2)
    assert squares_beyond(gray, without_bottom_row, Chessboard(9, 5, 0.03)) == "bottom"


def test_reversed_corner_order_is_matched():
    pts = np.array([[10, 10], [20, 10], [30, 10], [10, 20], [20, 20], [30, 20]], np.float32).reshape(-1, 1, 2)
    shifted = pts + np.float32([-5, 0])
    assert np.array_equal(match_order(pts, shifted[::-1]), shifted)
    assert np.array_equal(match_order(pts, shifted), shifted)


def test_pairing_by_number_and_detection_size(rendered):
    pairs, unpaired = pair_images(*rendered)
    assert len(pairs) == POSES and not unpaired
    detections, rejected, size = detect(pairs[:2], BOARD)
    assert size == (640, 480) and not rejected
    assert all(d.left.shape == (BOARD.corner_count, 1, 2) for d in detections)


def test_the_same_view_over_and_over_is_refused(calibrated):
    one = calibrated.detections[0]
    expected = r"only 1 usable image pairs of 10 .*; rejected: 9 x same view as pair_000"
    with pytest.raises(ConfigError, match=expected):
        calibrate([one] * 10, BOARD, calibrated.image_size)


def test_views_that_constrain_nothing_are_not_written(calibrated):
    # One pose slid sideways a few pixels at a time: no tilt variety, so the fit is broken and must
    # raise rather than be written.
    d = calibrated.detections[0]
    flat = [type(d)(d.pair, d.left + np.float32([3 * i, 0]), d.right + np.float32([3 * i, 0]))
            for i in range(8)]
    with pytest.raises(CalibrationError, match="the result is unusable"):
        calibrate(flat, BOARD, calibrated.image_size, reject_outliers=False)


def test_noisy_corners_in_few_views_are_warned_about(calibrated):
    rng = np.random.default_rng(3)
    noisy = [type(d)(d.pair, d.left + rng.normal(0, 1.5, d.left.shape).astype(np.float32),
                     d.right + rng.normal(0, 1.5, d.right.shape).astype(np.float32))
             for d in calibrated.detections[:8]]
    result = calibrate(noisy, BOARD, calibrated.image_size, reject_outliers=False)
    assert any("intrinsics poorly constrained" in w for w in result.warnings)
    assert any(w.startswith("pair RMS") for w in result.warnings)
