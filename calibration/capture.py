"""Chessboard pairs from the robot's own stereo head, through the HAL (``StereoHead.capture``).

A pair is kept when the board is found in both images and the view differs from the pairs kept so
far; the loop stops at the target count, or raises ConfigError at the deadline saying how many it
found. Between shots a ``BoardPresenter`` changes the view: in simulation it moves a chessboard in
front of the head (the sim backend's ``calibration_board`` tool); on the real robot the operator moves the
board and the presenter only waits a moment. Only the presenter knows which backend it runs on.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calibration.board import Chessboard, find_corners, match_order
from calibration.stereo import DUPLICATE_PX
from robot_hal import ConfigError, Robot, StereoFrame

# Every this many captures, one that missed the board says how the search goes (the operator sees progress).
STILL_LOOKING_EVERY = 20


class BoardPresenter(ABC):
    """Whoever holds the board: changes the view before each capture."""

    # Give up after this many captures without reaching the count (None: only the deadline counts).
    max_attempts: int | None = None

    def prepare(self, robot: Robot) -> None:  # noqa: B027 - optional hook
        """Called once, with the robot connected, before the first capture."""

    @abstractmethod
    def next_view(self, attempt: int, kept: int) -> None:
        """Change the view before capture number ``attempt`` (``kept`` pairs kept so far)."""

    def finish(self) -> None:  # noqa: B027 - optional hook
        """Called once after the last capture, also when the capture failed."""


class OperatorPresenter(BoardPresenter):
    """On hardware a person moves the board; this only paces the captures."""

    def __init__(self, period_s: float = 0.5, sleep: Callable[[float], None] = time.sleep):
        self.period_s = period_s
        self.sleep = sleep

    def next_view(self, attempt: int, kept: int) -> None:
        if attempt:
            self.sleep(self.period_s)


@dataclass(frozen=True)
class CaptureResult:
    pairs: list[tuple[np.ndarray, np.ndarray]]  # kept (left, right) RGB images
    attempts: int
    seconds: float


def _gray(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img


def _differs(corners: tuple[np.ndarray, np.ndarray], kept: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    """A view is new unless every corner of both images is within DUPLICATE_PX of a kept view's."""
    for left, right in kept:
        if all(float(np.mean(np.linalg.norm((a - b).reshape(-1, 2), axis=1))) < DUPLICATE_PX
               for a, b in ((corners[0], left), (corners[1], right))):
            return False
    return True


def capture_pairs(robot: Robot, board: Chessboard, count: int, presenter: BoardPresenter, *,
                  timeout_s: float = 120.0, progress: Callable[[str], None] = print,
                  monotonic: Callable[[], float] = time.monotonic) -> CaptureResult:
    """Capture until ``count`` pairs show the board in both images; the robot must be connected.

    ``progress`` gets one line per kept pair (the running count). Fewer than ``count`` pairs by
    ``timeout_s`` (wall clock) or by the presenter's ``max_attempts`` raises ConfigError.
    """
    if count < 1:
        raise ConfigError(f"--pairs {count}: expected at least 1")
    start = monotonic()
    kept_images: list[tuple[np.ndarray, np.ndarray]] = []
    kept_corners: list[tuple[np.ndarray, np.ndarray]] = []
    attempts = 0
    seen_one = 0  # captures where the board was found in one image only
    note = None  # why a found board was refused (e.g. it has more corners than --board says)
    presenter.prepare(robot)
    try:
        while len(kept_images) < count:
            elapsed = monotonic() - start
            out_of_tries = presenter.max_attempts is not None and attempts >= presenter.max_attempts
            if elapsed > timeout_s or out_of_tries:
                why = f"after {attempts} captures" if out_of_tries else f"in {timeout_s:g} s"
                if note:
                    hint = f"; {note}"
                elif seen_one:
                    hint = f"; the board was seen by one camera only in {seen_one}"
                else:
                    hint = (f"; is the board in view of both cameras, and does it have {board.cols}x{board.rows} "
                            f"inner corners ({board.cols + 1}x{board.rows + 1} squares)? check --board")
                raise ConfigError(f"stereo capture on the {robot.backend} robot: only {len(kept_images)} of "
                                  f"{count} pairs showed the board in both images {why}{hint}")
            presenter.next_view(attempts, len(kept_images))
            frame: StereoFrame = robot.head.capture()
            attempts += 1
            left, note_l = find_corners(_gray(frame.left), board)
            right, note_r = find_corners(_gray(frame.right), board)
            note = note_l or note_r or note
            if left is None or right is None:
                seen_one += (left is None) != (right is None)
                if attempts % STILL_LOOKING_EVERY == 0:
                    progress(f"still looking: {len(kept_images)}/{count} pairs after {attempts} captures"
                             + (f" (board seen by one camera only in {seen_one})" if seen_one else ""))
                continue
            corners = (left, match_order(left, right))
            if not _differs(corners, kept_corners):
                continue
            kept_corners.append(corners)
            kept_images.append((frame.left, frame.right))
            progress(f"pair {len(kept_images)}/{count} (capture {attempts})")
    finally:
        presenter.finish()
    return CaptureResult(kept_images, attempts, monotonic() - start)


def save_pairs(pairs: list[tuple[np.ndarray, np.ndarray]], left_dir: Path, right_dir: Path) -> None:
    """``left_dir/pair_000.png`` and ``right_dir/pair_000.png``, ...; the folders are created."""
    for folder in (left_dir, right_dir):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ConfigError(f"{folder}: cannot create the image folder ({e.strerror})") from None
    for i, (left, right) in enumerate(pairs):
        for folder, img in ((left_dir, left), (right_dir, right)):
            path = folder / f"pair_{i:03d}.png"
            bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
            if not cv2.imwrite(str(path), bgr):
                raise ConfigError(f"{path}: cannot write the image")
