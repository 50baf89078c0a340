"""The cameras OpenCV can open on this machine, for ``devlearn find-cameras``: each one's index or path,
resolution and frame rate, one frame of it, whether it is a side-by-side stereo device, and the
``[serial.cameras]`` lines (backends/serial/config.py) that would use them.

Candidates are the /dev/video* devices (V4L2: index N is /dev/videoN) and the indices 0..N-1; a
stable /dev/v4l/by-id name is preferred in the lines, as /dev/videoN may change between boots.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Frames read before the one kept: a camera's first frames are often dark while its exposure settles.
WARMUP_FRAMES = 3
# A side-by-side device's frame is two 4:3 or 16:9 images next to each other (within this fraction).
PAIR_ASPECTS = (2 * 4 / 3, 2 * 16 / 9)
ASPECT_TOLERANCE = 0.05


@dataclass(frozen=True)
class FoundCamera:
    device: int | str  # what OpenCV opened: an index, or a path
    path: str | None  # /dev/videoN, when known
    by_id: str | None  # /dev/v4l/by-id/..., when udev made one
    width: int
    height: int
    fps: float
    frame: np.ndarray  # one BGR frame, as OpenCV gives it

    @property
    def side_by_side(self) -> bool:
        aspect = self.width / self.height
        return any(abs(aspect - pair) <= ASPECT_TOLERANCE * pair for pair in PAIR_ASPECTS)

    @property
    def config_value(self) -> int | str:
        """What ``[serial.cameras] left``/``right`` should say: the stable name when there is one."""
        return self.by_id or self.device

    @property
    def label(self) -> str:
        name = f"index {self.device}" if isinstance(self.device, int) else str(self.device)
        return name + (f" ({self.path})" if self.path and self.path != self.device else "")

    @property
    def file_stem(self) -> str:
        return Path(self.path).name if self.path else f"camera{self.device}"


def _opencv_capture(device):
    import cv2

    return cv2.VideoCapture(device)


def _quiet_opencv() -> None:
    """Absent indices make OpenCV warn on stderr, one line each: expected here, so silenced."""
    try:
        import cv2

        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    except (ImportError, AttributeError):
        pass


FPS_PROPERTY = 5  # cv2.CAP_PROP_FPS


class CameraFinder:
    """``capture(device)`` opens a device as ``cv2.VideoCapture`` does (``isOpened``, ``read``, ``get``,
    ``release``); ``dev``: where the video devices and /dev/v4l/by-id are."""

    def __init__(self, capture: Callable | None = None, dev: Path = Path("/dev"), indices: int = 10):
        self.capture = capture
        self.dev = dev
        self.indices = indices

    def candidates(self) -> list[tuple[int | str, str | None]]:
        """(device to open, its /dev/videoN path or None): every /dev/videoN (opened by index N), then
        the indices 0..indices-1 no device file names."""
        out, seen = [], set()
        for path in sorted(self.dev.glob("video*"), key=lambda p: (len(p.name), p.name)):
            match = re.fullmatch(r"video(\d+)", path.name)
            if match:
                index = int(match.group(1))
                seen.add(index)
                out.append((index, str(path)))
        out += [(i, None) for i in range(self.indices) if i not in seen]
        return out

    def _by_id(self) -> dict[str, str]:
        try:
            links = sorted((self.dev / "v4l" / "by-id").iterdir())
        except OSError:
            return {}
        return {os.path.realpath(link): str(link) for link in links}

    def find(self) -> list[FoundCamera]:
        capture = self.capture or _opencv_capture
        if self.capture is None:
            _quiet_opencv()
        names = self._by_id()
        found = []
        for device, path in self.candidates():
            cap = capture(device)
            try:
                if not cap.isOpened():
                    continue
                frame = None
                for _ in range(WARMUP_FRAMES):
                    ok, image = cap.read()
                    if ok and image is not None:
                        frame = image
                if frame is None:  # opens but gives no frames: a metadata node of a UVC camera
                    continue
                fps = float(cap.get(FPS_PROPERTY) or 0.0)
            finally:
                cap.release()
            height, width = frame.shape[:2]
            by_id = names.get(os.path.realpath(path)) if path else None
            found.append(FoundCamera(device, path, by_id, width, height, fps, frame))
        return found

    @staticmethod
    def config_lines(cameras: list[FoundCamera]) -> list[str]:
        return config_lines(cameras)

    @staticmethod
    def save(camera: FoundCamera, folder: Path) -> Path:
        import cv2

        path = folder / f"find-cameras-{camera.file_stem}.png"
        if not cv2.imwrite(str(path), camera.frame):
            raise OSError(f"{path}: could not be written")
        return path


def config_lines(cameras: list[FoundCamera]) -> list[str]:
    """The ``[serial.cameras]`` table for the cameras found: a side-by-side device if there is one,
    else the first two of the same resolution (left, right: check them in the saved frames)."""
    def value(c: FoundCamera) -> str:
        v = c.config_value
        return str(v) if isinstance(v, int) else f'"{v}"'

    pair = next((c for c in cameras if c.side_by_side), None)
    if pair is not None:
        return ["[serial.cameras]", 'kind = "opencv"', f"left = {value(pair)}   # one side-by-side device: "
                f"{pair.width}x{pair.height}, each eye {pair.width // 2}x{pair.height}", "side_by_side = true"]
    for i, a in enumerate(cameras):
        b = next((c for c in cameras[i + 1:] if (c.width, c.height) == (a.width, a.height)), None)
        if b is not None:
            return ["[serial.cameras]", 'kind = "opencv"', f"left = {value(a)}", f"right = {value(b)}   # swap "
                    "them if the saved frames show the right eye's view as left"]
    return []

