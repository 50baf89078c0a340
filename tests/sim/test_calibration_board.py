"""The sim-only calibration chessboard: placed where asked, and drawn with its squares where they belong."""

from __future__ import annotations

import numpy as np
import pytest

from backends.sim._pybullet import p
from backends.sim.calibration_board import CalibrationBoard, _quaternion
from robot_hal import LifecycleError

from .helpers import ideal_robot


def test_quaternion_round_trips_every_kind_of_rotation():
    rng = np.random.default_rng(1)
    rotations = [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for _ in range(200):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rotations.append(q * np.sign(np.linalg.det(q)))
    for rot in rotations:
        back = np.array(p.getMatrixFromQuaternion(_quaternion(rot))).reshape(3, 3)
        assert np.allclose(back, rot, atol=1e-9)


def test_board_appears_where_placed_in_the_left_camera_frame():
    robot = ideal_robot()
    with pytest.raises(LifecycleError):
        CalibrationBoard(robot, 9, 6, 0.025)
    robot.connect()
    try:
        board = CalibrationBoard(robot, 9, 6, 0.025)
        empty = robot.head.capture().left
        pose = np.eye(4)
        pose[:3, 3] = (-0.1, -0.0625, 0.4)  # board centre on the optical axis, 0.4 m ahead
        board.place_in_view(pose)
        shown = robot.head.capture().left
        model = robot.head.camera_model.left
        grey = shown.mean(axis=2)
        # As OpenCV's pattern (and calibration.synthetic): the square after the first inner corner is dark,
        # its neighbours along x and y light.
        u0, v0 = model.cx + model.fx * -0.1 / 0.4, model.cy + model.fy * -0.0625 / 0.4
        step = model.fx * 0.025 / 0.4
        assert grey[int(v0 + step / 2), int(u0 + step / 2)] < 40
        assert grey[int(v0 + step / 2), int(u0 - step / 2)] > 100
        assert grey[int(v0 - step / 2), int(u0 + step / 2)] > 100
        board.hide()
        assert np.array_equal(robot.head.capture().left, empty)
        board.remove()
    finally:
        robot.close()
