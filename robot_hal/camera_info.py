"""The ROS ``camera_info`` YAML format, and conversions to and from the HAL's camera models.

A file holds one camera: ``image_width``, ``image_height``, ``camera_name``, ``camera_matrix`` (K,
3x3), ``distortion_model`` and ``distortion_coefficients`` (D), ``rectification_matrix`` (R, 3x3)
and ``projection_matrix`` (P, 3x4). K and D describe the raw image; R and P the rectified one. The
right camera of a rectified pair carries the baseline in ``P[0,3] = -fx' * baseline``.

Read with PyYAML's ``safe_load``, written with ``safe_dump`` (matrix data as flow lists, as ROS writes them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from robot_hal.configfile import describe, read_text
from robot_hal.errors import ConfigError
from robot_hal.types import CameraModel, StereoCameraModel

_IDENTITY3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
# Largest image side a file may give (pixels): beyond any camera here (8K is 7680 wide); a typo of
# 100000x100000 would otherwise reach OpenCV as a 100+ GB rectification map.
MAX_IMAGE_SIDE = 8192


@dataclass(frozen=True)
class CameraInfo:
    """One camera's calibration, as in a ROS camera_info file. Matrices are row-major tuples."""

    width: int
    height: int
    name: str
    K: tuple[float, ...]  # 3x3 intrinsics of the raw image
    D: tuple[float, ...]  # plumb_bob: k1, k2, p1, p2, k3
    R: tuple[float, ...] = _IDENTITY3  # 3x3 rotation raw camera -> rectified camera
    P: tuple[float, ...] = field(default=())  # 3x4 projection of the rectified image; default [K | 0]
    distortion_model: str = "plumb_bob"

    def __post_init__(self) -> None:
        if not self.P:
            object.__setattr__(self, "P", tuple(self.K[0:3]) + (0.0,) + tuple(self.K[3:6]) + (0.0,)
                               + tuple(self.K[6:9]) + (0.0,))
        for key, values, n in (("camera_matrix", self.K, 9), ("rectification_matrix", self.R, 9),
                               ("projection_matrix", self.P, 12)):
            if len(values) != n:
                raise ValueError(f"{key}: expected {n} numbers, got {len(values)}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")

    @property
    def k_matrix(self) -> np.ndarray:
        return np.array(self.K, dtype=float).reshape(3, 3)

    @property
    def r_matrix(self) -> np.ndarray:
        return np.array(self.R, dtype=float).reshape(3, 3)

    @property
    def p_matrix(self) -> np.ndarray:
        return np.array(self.P, dtype=float).reshape(3, 4)

    @property
    def baseline(self) -> float:
        """Metres to the left camera of the rectified pair (0 for the left camera itself)."""
        return -self.P[3] / self.P[0]


# ---- conversions to and from robot_hal models ----

def camera_model(info: CameraInfo, rectified: bool = True) -> CameraModel:
    """The HAL model of the rectified image (from P, no distortion) or of the raw image (K and D)."""
    if rectified:
        p = info.P
        return CameraModel(info.width, info.height, p[0], p[5], p[2], p[6], (0.0,) * 5)
    k = info.K
    return CameraModel(info.width, info.height, k[0], k[4], k[2], k[5], tuple(info.D))


def stereo_model(left: CameraInfo, right: CameraInfo) -> StereoCameraModel:
    """The rectified pair a backend hands to the learner; the baseline comes from the right P."""
    if (left.width, left.height) != (right.width, right.height):
        raise ValueError(f"left is {left.width}x{left.height} but right is {right.width}x{right.height}")
    return StereoCameraModel(camera_model(left), camera_model(right), right.baseline)


def info_from_model(model: CameraModel, name: str, baseline: float = 0.0) -> CameraInfo:
    """A camera_info for an ideal camera (R = I, P = [K | Tx]), e.g. the simulator's."""
    k = (model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0)
    p = (model.fx, 0.0, model.cx, -model.fx * baseline, 0.0, model.fy, model.cy, 0.0, 0.0, 0.0, 1.0, 0.0)
    d = tuple(float(x) for x in model.distortion) + (0.0,) * max(0, 5 - len(model.distortion))
    return CameraInfo(model.width, model.height, name, k, d, _IDENTITY3, p)


def infos_from_stereo_model(model: StereoCameraModel, name: str = "stereo") -> tuple[CameraInfo, CameraInfo]:
    return (info_from_model(model.left, f"{name}_left"),
            info_from_model(model.right, f"{name}_right", baseline=model.baseline))


def load_stereo_model(folder: Path | str) -> StereoCameraModel:
    """Read ``left.yaml`` and ``right.yaml`` of ``folder`` into the rectified StereoCameraModel."""
    folder = Path(folder)
    left, right = read_camera_info(folder / "left.yaml"), read_camera_info(folder / "right.yaml")
    try:
        return stereo_model(left, right)
    except ValueError as e:
        raise ConfigError(f"{folder}: {e}") from None


def save_stereo_infos(folder: Path | str, left: CameraInfo, right: CameraInfo) -> tuple[Path, Path]:
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{folder}: cannot create the folder ({e.strerror})") from None
    return write_camera_info(folder / "left.yaml", left), write_camera_info(folder / "right.yaml", right)


def save_stereo_model(folder: Path | str, model: StereoCameraModel, name: str = "stereo"
                      ) -> tuple[Path, Path]:
    """Write an ideal pair (e.g. the simulator's) as left.yaml and right.yaml in ``folder``."""
    return save_stereo_infos(folder, *infos_from_stereo_model(model, name))


def rectification_maps(info: CameraInfo) -> tuple[np.ndarray, np.ndarray]:
    """Maps for ``cv2.remap`` that turn this camera's raw image into its rectified image."""
    import cv2  # only a backend that rectifies needs OpenCV here

    size = (info.width, info.height)
    return cv2.initUndistortRectifyMap(info.k_matrix, np.array(info.D), info.r_matrix, info.p_matrix, size,
                                       cv2.CV_16SC2)


# ---- writing ----

def format_camera_info(info: CameraInfo) -> str:
    def matrix(rows: int, cols: int, values: Sequence[float]) -> dict:
        return {"rows": rows, "cols": cols, "data": [float(v) for v in values]}

    doc = {
        "image_width": info.width,
        "image_height": info.height,
        "camera_name": info.name,
        "camera_matrix": matrix(3, 3, info.K),
        "distortion_model": info.distortion_model,
        "distortion_coefficients": matrix(1, len(info.D), info.D),
        "rectification_matrix": matrix(3, 3, info.R),
        "projection_matrix": matrix(3, 4, info.P),
    }
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def write_camera_info(path: Path | str, info: CameraInfo) -> Path:
    path = Path(path)
    try:
        path.write_text(format_camera_info(info))
    except OSError as e:
        raise ConfigError(f"{path}: cannot write ({e.strerror})") from None
    return path


# ---- reading ----

def read_camera_info(path: Path | str) -> CameraInfo:
    """Parse a camera_info YAML file; anything missing or malformed raises ConfigError naming file and key."""
    path = Path(path)
    text = read_text(path)
    return parse_camera_info(text, source=str(path))


def parse_camera_info(text: str, source: str = "<camera_info>") -> CameraInfo:
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        reason = " ".join(str(e).split())
        raise ConfigError(f"{source}: not a readable camera_info YAML ({reason})") from None
    except RecursionError:
        raise ConfigError(f"{source}: not a readable camera_info YAML (nested too deeply)") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: expected a mapping of camera_info keys at the top level")

    def get(key: str) -> Any:
        if key not in doc:
            raise ConfigError(f"{source}: {key}: missing")
        return doc[key]

    def side(key: str) -> int:
        value = get(key)
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_IMAGE_SIDE:
            raise ConfigError(f"{source}: {key}: expected a positive integer of at most {MAX_IMAGE_SIDE} "
                              f"pixels, got {describe(value)}")
        return value

    def matrix(key: str, shape: tuple[int, int] | None) -> tuple[float, ...]:
        m = get(key)
        if not isinstance(m, dict) or "data" not in m:
            raise ConfigError(f"{source}: {key}: expected a mapping with rows, cols and data")
        data = m["data"]
        if not isinstance(data, list) or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                                 for v in data):
            raise ConfigError(f"{source}: {key}: data must be a list of numbers")
        rows, cols = m.get("rows", 1), m.get("cols", len(data))
        if not isinstance(rows, int) or not isinstance(cols, int) or rows * cols != len(data):
            raise ConfigError(f"{source}: {key}: rows {rows} x cols {cols} does not match "
                              f"{len(data)} numbers")
        if shape is not None and (rows, cols) != shape:
            raise ConfigError(f"{source}: {key}: expected {shape[0]}x{shape[1]}, got {rows}x{cols}")
        values = tuple(float(v) for v in data)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"{source}: {key}: numbers must be finite")
        return values

    model = str(doc.get("distortion_model", "plumb_bob"))
    d = matrix("distortion_coefficients", None) if "distortion_coefficients" in doc else (0.0,) * 5
    if model == "plumb_bob" and len(d) != 5:
        raise ConfigError(f"{source}: distortion_coefficients: plumb_bob needs 5 numbers, got {len(d)}")
    k = matrix("camera_matrix", (3, 3))
    r = matrix("rectification_matrix", (3, 3)) if "rectification_matrix" in doc else _IDENTITY3
    p = matrix("projection_matrix", (3, 4)) if "projection_matrix" in doc else ()
    # The focal lengths divide everything downstream (the baseline is -P[3] / P[0]).
    for key, values, fy in (("camera_matrix", k, 4), ("projection_matrix", p, 5)):
        if values and not (values[0] > 0 and values[fy] > 0):
            raise ConfigError(f"{source}: {key}: the focal lengths (data[0], data[{fy}]) must be positive, "
                              f"got {values[0]} and {values[fy]}")
    name = doc.get("camera_name")
    return CameraInfo(side("image_width"), side("image_height"), "" if name is None else str(name),
                      k, d, r, p, model)
