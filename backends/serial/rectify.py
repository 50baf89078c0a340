"""Rectified stereo frames for the serial robot, from a stereo calibration in ROS camera_info files.

``[serial.cameras] calibration = "DIR"`` names a folder with ``left.yaml`` and ``right.yaml`` (as
``devlearn calibrate stereo`` writes them). Every frame is remapped (``cv2.initUndistortRectifyMap``
once, ``cv2.remap`` per frame) into the rectified pair: no lens distortion, a scene point on the same
row in both images, and the head reports the rectified model (focal length, principal points, the
baseline from the right projection), so the learner computes disparity exactly as in simulation,
where the cameras are ideal. The sim's own model exported in the same format
(``devlearn calibrate export-sim``) gives identity maps.

The camera_info reader lives in ``calibration.camera_info`` and is imported only when a calibration
is configured.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from backends.serial.cameras import CameraSource, StereoImages
from robot_hal import CameraConfig, ConfigError, StereoCameraModel


class StereoRectifier:
    """Remap maps of both cameras and the rectified model, from ``folder/left.yaml`` and ``right.yaml``."""

    def __init__(self, folder: Path | str):
        from robot_hal.camera_info import read_camera_info, rectification_maps, stereo_model

        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ConfigError(f"{self.folder}: serial.cameras.calibration: no such folder (expected left.yaml "
                              "and right.yaml from `devlearn calibrate stereo`)")
        self.left_info = read_camera_info(self.folder / "left.yaml")
        self.right_info = read_camera_info(self.folder / "right.yaml")
        try:
            self.model: StereoCameraModel = stereo_model(self.left_info, self.right_info)
        except ValueError as e:
            raise ConfigError(f"{self.folder}: {e}") from None
        if not self.model.baseline > 0:
            raise ConfigError(f"{self.folder / 'right.yaml'}: projection_matrix: the right camera carries no "
                              f"baseline (P[0,3] = {self.right_info.P[3]}); is it a rectified stereo pair?")
        self.size = (self.left_info.width, self.left_info.height)
        self.maps = (rectification_maps(self.left_info), rectification_maps(self.right_info))

    def check_size(self, width: int, height: int) -> None:
        if (width, height) != self.size:
            raise ConfigError(f"{self.folder}: the calibration is for {self.size[0]}x{self.size[1]} images, the "
                              f"cameras capture {width}x{height} ([robot.camera]); calibrate at that size")

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        out = []
        for img, (m1, m2) in zip((left, right), self.maps, strict=True):
            if (img.shape[1], img.shape[0]) != self.size:
                raise ConfigError(f"{self.folder}: a {img.shape[1]}x{img.shape[0]} frame does not match the "
                                  f"calibration's {self.size[0]}x{self.size[1]}")
            out.append(cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
        return out[0], out[1]


class RectifyingSource(CameraSource):
    """Wraps a raw source; ``grab`` returns the rectified pair."""

    def __init__(self, raw: CameraSource, rectifier: StereoRectifier):
        super().__init__(raw.width, raw.height, raw.clock)
        self.raw = raw
        self.rectifier = rectifier
        self.live = raw.live

    def describe(self, eyes: tuple[str, ...]) -> str:
        return self.raw.describe(eyes)

    def open(self) -> None:
        self.raw.open()

    def close(self) -> None:
        self.raw.close()

    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        images = self.raw.grab(head)
        left, right = self.rectifier.rectify(images.left, images.right)
        return StereoImages(left, right, images.stamp_left, images.stamp_right)


def rectifying_source(raw: CameraSource, folder: Path, camera: CameraConfig
                      ) -> tuple[RectifyingSource, StereoCameraModel]:
    """The rectifying wrapper of ``raw`` and the model the head reports; sizes must agree with [robot.camera]."""
    rectifier = StereoRectifier(folder)
    rectifier.check_size(camera.width, camera.height)
    return RectifyingSource(raw, rectifier), rectifier.model
