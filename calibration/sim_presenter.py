"""The simulated caretaker of a stereo capture: holds a chessboard in front of the sim robot's head.

Board poses are drawn as ``synthetic.random_pose`` draws them for rendered shots (tilted, near and
far, aimed at a 3x3 grid of image spots in turn), in the left camera's frame, and handed to the sim
robot's own tool ``robot.calibration_board`` (only the sim has one). The poses use the head's ideal model
only to keep the board in view, as a person would by watching a preview: the calibration itself
sees nothing but the captured images. The arm is swung aside first so it does not hide the board.
"""

from __future__ import annotations

import numpy as np

from calibration.board import Chessboard
from calibration.capture import BoardPresenter
from calibration.synthetic import RenderSettings, StereoRig, random_pose
from robot_hal import ConfigError, Robot

# Where the head looks while the board is shown, and where the arm waits (rad), in the joints' limits.
HEAD_POSE = {"pan": -0.7, "tilt": -0.25}
SPOTS = [(x, y) for y in (0.1, 0.5, 0.9) for x in (0.1, 0.5, 0.9)]


class SimBoardPresenter(BoardPresenter):
    def __init__(self, board: Chessboard, seed: int = 0, max_attempts: int = 60,
                 settings: RenderSettings | None = None):
        self.board = board
        self.rng = np.random.default_rng(seed)
        self.max_attempts = max_attempts
        self.settings = settings or RenderSettings(apparent_width=(0.5, 0.9), max_tilt=0.6, max_roll=0.4,
                                                   margin_px=6.0, seed=seed)
        self._board = None
        self._rig: StereoRig | None = None

    def prepare(self, robot: Robot) -> None:
        board = robot.calibration_board(self.board.cols, self.board.rows, self.board.square)  # sim only
        robot.enable()
        head = {n: min(max(v, robot.head.specs[n].lower), robot.head.specs[n].upper)
                for n, v in HEAD_POSE.items()}
        robot.head.move(head, timeout=3.0)
        shoulder = robot.arm.specs["shoulder"]
        robot.arm.move({"shoulder": shoulder.upper}, timeout=3.0)
        model = robot.head.camera_model
        # The ideal rig: both cameras the rectified model, the right one displaced by the baseline.
        self._rig = StereoRig(model.left, model.right, model.baseline, (0.0, 0.0, 0.0))
        self._board = board

    def next_view(self, attempt: int, kept: int) -> None:
        assert self._board is not None and self._rig is not None, "prepare() first"
        target = SPOTS[attempt % len(SPOTS)]
        try:
            rot, t = random_pose(self._rig, self.board, self.settings, self.rng, target=target)
        except RuntimeError as e:
            raise ConfigError(f"--board {self.board.cols}x{self.board.rows} --square {self.board.square:g}: "
                              f"{e}") from None
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot, t
        self._board.place_in_view(pose)

    def finish(self) -> None:
        if self._board is not None:
            self._board.remove()
            self._board = None
