"""Where the stereo head's images come from: a small interface, OpenCV cameras, and a test double.

A source returns left and right RGB images with their clock stamps; the head pairs each capture with
the joint state read closest in time. ``grab`` is given the head state read just before it, which
real cameras ignore and a digital-twin source (images rendered by the simulator for the pose the
servos report) renders from.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from robot_hal import Clock, HalConnectionError, HalTimeoutError


@dataclass(frozen=True)
class StereoImages:
    left: np.ndarray  # H x W x 3 uint8 RGB
    right: np.ndarray
    stamp_left: float  # clock seconds
    stamp_right: float

    @property
    def stamp(self) -> float:
        return (self.stamp_left + self.stamp_right) / 2


class CameraSource(ABC):
    """Two images at ``width`` x ``height``; ``open`` before ``grab``, ``close`` is idempotent.
    ``live``: its frames change when the head turns (a fixed test pattern's do not), so the head may
    take the same frame over and over while it turns for a frozen camera."""

    live = True

    def __init__(self, width: int, height: int, clock: Clock):
        self.width = width
        self.height = height
        self.clock = clock

    def open(self) -> None:  # noqa: B027 - optional hook
        """Acquire the devices."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the devices."""

    def describe(self, eyes: tuple[str, ...]) -> str:
        """The cameras of ``eyes`` ("left", "right") as a user would look for them."""
        return " and ".join(eyes) + (" camera" if len(eyes) == 1 else " cameras")

    @abstractmethod
    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        """One capture of both eyes, as close together in time as the source allows. ``head``: pan and
        tilt (rad) read just before, for sources that render the view."""


class OpenCVStereoSource(CameraSource):
    """Two ``cv2.VideoCapture`` devices, or one side-by-side device (left half, right half).

    Both devices ``grab()`` first and ``retrieve()`` after, so the two exposures are close together;
    ``flush`` grabs are dropped first because drivers buffer frames that lag the head.
    """

    def __init__(
        self,
        left: int | str,
        right: int | str | None,
        width: int,
        height: int,
        clock: Clock,
        side_by_side: bool = False,
        flush: int = 1,
    ):
        super().__init__(width, height, clock)
        if right is None and not side_by_side:
            raise ValueError("cameras: give a right device, or side_by_side = true")
        self.devices = (left,) if side_by_side else (left, right)
        self.side_by_side = side_by_side
        self.flush = flush
        self._caps: list = []

    def describe(self, eyes: tuple[str, ...]) -> str:
        if self.side_by_side:
            return f"{' and '.join(eyes)} half of camera {self.devices[0]!r}"
        return " and ".join(f"{eye} camera {self.devices[0 if eye == 'left' else 1]!r}" for eye in eyes)

    def open(self) -> None:
        import cv2

        if self._caps:
            return
        for device in self.devices:
            cap = cv2.VideoCapture(device)
            if not cap.isOpened():
                self.close()
                raise HalConnectionError(
                    f"camera {device!r}: cannot open (check the index with v4l2-ctl "
                    "--list-devices, and that no other program holds it)"
                )
            width = self.width * (2 if self.side_by_side else 1)
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            self._caps.append(cap)

    def close(self) -> None:
        for cap in self._caps:
            cap.release()
        self._caps = []

    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        import cv2

        if not self._caps:
            raise HalConnectionError("cameras: not open")
        for _ in range(self.flush):
            for cap in self._caps:
                cap.grab()
        stamps = []
        for device, cap in zip(self.devices, self._caps, strict=True):
            if not cap.grab():
                raise HalTimeoutError(f"camera {device!r}: no frame")
            stamps.append(self.clock.now())
        frames = []
        for device, cap in zip(self.devices, self._caps, strict=True):
            ok, frame = cap.retrieve()
            if not ok or frame is None:
                raise HalTimeoutError(f"camera {device!r}: frame could not be decoded")
            frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        if self.side_by_side:
            half = frames[0].shape[1] // 2
            frames = [frames[0][:, :half], frames[0][:, half : 2 * half]]
            stamps = stamps * 2
        left, right = (self._fit(f) for f in frames)
        return StereoImages(left, right, stamps[0], stamps[1])

    def _fit(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        if frame.shape[:2] != (self.height, self.width):
            frame = cv2.resize(frame, (self.width, self.height), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(frame)


class StaticCameraSource(CameraSource):
    """TEST DOUBLE: the same synthetic pattern every time (a grey gradient with a yellow disc, shifted
    between the eyes by a fixed disparity). For tests and bus-only bring-up; it sees nothing real."""

    live = False  # a fixed pattern: never "frozen"

    def __init__(self, width: int, height: int, clock: Clock, disparity_px: int = 6):
        super().__init__(width, height, clock)
        ys, xs = np.mgrid[0:height, 0:width]
        base = np.empty((height, width, 3), np.uint8)
        base[...] = (60 + 100 * ys / max(1, height - 1))[..., None].astype(np.uint8)
        self._images = []
        for shift in (disparity_px // 2, -(disparity_px - disparity_px // 2)):
            img = base.copy()
            disc = (xs - (width / 2 + shift)) ** 2 + (ys - height / 2) ** 2 <= (min(width, height) / 10) ** 2
            img[disc] = (230, 210, 40)
            self._images.append(img)

    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        now = self.clock.now()
        return StereoImages(self._images[0].copy(), self._images[1].copy(), now, now)
