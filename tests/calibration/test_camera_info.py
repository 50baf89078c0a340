"""camera_info YAML: round trips, the HAL model conversions, hand-written files, one-line errors."""

from __future__ import annotations

import pytest
import yaml

from robot_hal import CameraModel, ConfigError
from robot_hal.camera_info import (
    CameraInfo,
    camera_model,
    format_camera_info,
    info_from_model,
    load_stereo_model,
    parse_camera_info,
    read_camera_info,
    save_stereo_model,
    write_camera_info,
)
from robot_hal.description import CameraConfig

INFO = CameraInfo(
    640, 480, "narrow_stereo/right",
    K=(501.25, 0.0, 321.0625, 0.0, 502.5, 238.75, 0.0, 0.0, 1.0),
    D=(-0.1003, 0.0021, 1.5e-05, -3e-06, 0.0),
    R=(0.9999, 0.0036, 0.0008, -0.0036, 0.9999, 0.0018, -0.0008, -0.0018, 1.0),
    P=(490.5, 0.0, 322.5, -29.43, 0.0, 490.5, 238.9, 0.0, 0.0, 0.0, 1.0, 0.0),
)


def test_write_read_round_trip_is_exact(tmp_path):
    path = write_camera_info(tmp_path / "right.yaml", INFO)
    assert read_camera_info(path) == INFO
    text = path.read_text()
    assert "distortion_model: plumb_bob" in text
    assert "1.5e-05" in text and "-3.0e-06" in text  # YAML 1.1 needs the dot to read a float


def test_stereo_model_round_trip(tmp_path):
    model = CameraConfig(width=320, height=240, fov_deg=58.0, baseline=0.0625).model()
    save_stereo_model(tmp_path, model, "sim")
    loaded = load_stereo_model(tmp_path)
    assert loaded.left == model.left and loaded.right == model.right
    assert loaded.baseline == pytest.approx(model.baseline, rel=1e-12)
    right = read_camera_info(tmp_path / "right.yaml")
    assert right.P[3] == pytest.approx(-model.right.fx * 0.0625)
    assert right.name == "sim_right"


def test_rectified_and_raw_models():
    rect = camera_model(INFO)
    assert (rect.fx, rect.fy, rect.cx, rect.cy) == (490.5, 490.5, 322.5, 238.9)
    assert rect.distortion == (0.0,) * 5
    raw = camera_model(INFO, rectified=False)
    assert (raw.fx, raw.fy, raw.cx, raw.cy) == (501.25, 502.5, 321.0625, 238.75)
    assert raw.distortion == INFO.D
    assert INFO.baseline == pytest.approx(29.43 / 490.5)


def test_default_projection_is_k_with_zero_translation():
    cam = CameraModel(160, 120, 100.0, 100.0, 79.5, 59.5)
    info = CameraInfo(160, 120, "c", (100.0, 0.0, 79.5, 0.0, 100.0, 59.5, 0.0, 0.0, 1.0), (0.0,) * 5)
    assert camera_model(info) == cam and info.baseline == 0.0


HAND_WRITTEN = """\
# written by a person, as ROS tools and editors do
image_width: 640
image_height: 480
camera_name: 'left camera'   # quoted, with a space
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0, 320.0,
         0, 500.0, 240.0,
         0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.1
  - 0.01
  - 0
  - 0
  - 0
rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
projection_matrix:
  rows: 3
  cols: 4
  data: [500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_reads_hand_written_yaml():
    info = parse_camera_info(HAND_WRITTEN, "left.yaml")
    assert info.name == "left camera"
    assert info.K == (500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0)
    assert info.D == (-0.1, 0.01, 0.0, 0.0, 0.0)
    assert info.R[0] == 1.0 and info.P[2] == 320.0
    assert parse_camera_info(format_camera_info(info)) == info


@pytest.mark.parametrize(("old", "new", "message"), [
    ("image_width: 640\n", "", "left.yaml: image_width: missing"),
    ("0, 0, 1]", "0, 0]", "left.yaml: camera_matrix: rows 3 x cols 3 does not match 8 numbers"),
    ("image_height: 480", "image_height: -4", "left.yaml: image_height: expected a positive integer"),
    ("  - 0.01\n", "", "left.yaml: distortion_coefficients: rows 1 x cols 5"),
    ("data: [500.0, 0.0, 320.0, 0.0,", "data: [500.0, 0.0, 320.0, x,", "left.yaml: projection_matrix: data"),
    ("0, 0, 1]", "0, 0, 1", "left.yaml: not a readable camera_info YAML"),
])
def test_errors_name_file_and_key_in_one_line(old, new, message):
    assert old in HAND_WRITTEN
    with pytest.raises(ConfigError) as err:
        parse_camera_info(HAND_WRITTEN.replace(old, new), "left.yaml")
    assert message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("key", "value"), [("image_width", 100000), ("image_height", 100000),
                                            ("image_width", 8193), ("image_height", 0), ("image_width", 640.5)])
def test_an_absurd_image_size_is_one_line_naming_file_and_key(tmp_path, key, value):
    """Read before any map is made: 100000x100000 would otherwise be an OpenCV allocation error."""
    info = info_from_model(CameraModel(160, 120, 100.0, 100.0, 79.5, 59.5), "cam")
    path = write_camera_info(tmp_path / "cam.yaml", info)
    doc = yaml.safe_load(path.read_text())
    doc[key] = value
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as err:
        read_camera_info(path)
    assert str(err.value) == (f"{path}: {key}: expected a positive integer of at most 8192 pixels, "
                              f"got {value!r}")


def test_the_largest_image_size_is_read(tmp_path):
    info = info_from_model(CameraModel(8192, 8192, 100.0, 100.0, 79.5, 59.5), "cam")
    assert read_camera_info(write_camera_info(tmp_path / "cam.yaml", info)).width == 8192


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"left\.yaml: no such file"):
        load_stereo_model(tmp_path)


@pytest.mark.parametrize(("key", "index"), [("camera_matrix", 0), ("camera_matrix", 4), ("projection_matrix", 0),
                                            ("projection_matrix", 5)])
def test_a_zero_focal_length_is_one_config_error(tmp_path, key, index):
    info = info_from_model(CameraModel(160, 120, 100.0, 100.0, 79.5, 59.5), "cam", baseline=0.06)
    path = write_camera_info(tmp_path / "cam.yaml", info)
    doc = yaml.safe_load(path.read_text())
    doc[key]["data"][index] = 0.0
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=f"{key}: the focal lengths"):
        read_camera_info(path)
