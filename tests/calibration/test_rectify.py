"""The backends use the calibration: the serial head rectifies frames with left.yaml/right.yaml and reports
the rectified model; the sim's ideal model, exported in the same files, gives identity maps."""

from __future__ import annotations

import argparse
import dataclasses

import cv2
import numpy as np
import pytest
import tomli_w

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot, load_config
from backends.serial.cameras import CameraSource, StereoImages
from backends.serial.rectify import StereoRectifier
from calibration import cli
from calibration.board import find_corners
from calibration.report import write_outputs
from robot_hal import ConfigError
from robot_hal.camera_info import load_stereo_model
from robot_hal.configfile import read_robot_toml

from .conftest import BOARD


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="devlearn calibrate")
    cli.add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


class FilesSource(CameraSource):
    """Raw frames from image files, as a distorting, toed-in camera pair would deliver them."""

    def __init__(self, pairs, clock):
        left = cv2.imread(str(pairs[0]), cv2.IMREAD_COLOR)
        super().__init__(left.shape[1], left.shape[0], clock)
        self.images = [cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB) for p in pairs]

    def grab(self, head=None):
        now = self.clock.now()
        return StereoImages(self.images[0].copy(), self.images[1].copy(), now, now)


@pytest.fixture(scope="module")
def stereo_dir(calibrated, tmp_path_factory):
    out = tmp_path_factory.mktemp("stereo_cal")
    write_outputs(out, calibrated, report=False)
    return out


def standalone(path) -> str:
    """A robot TOML with its ``extends`` resolved: one file whose keys a test can edit as text."""
    return tomli_w.dumps(read_robot_toml(path))


def bus_only(text: str, cameras: str) -> str:
    """config/emulated.toml without the twin, its [serial.cameras] kind line replaced by ``cameras``."""
    text = text.replace('world = "twin"', 'world = "none"')
    return text.replace('kind = "static-test-double"', cameras, 1)


def serial_robot(tmp_path, stereo_dir, width=640, height=480, cameras=None) -> EmulatedRobot:
    text = bus_only(standalone(DEFAULT_CONFIG), f'kind = "static-test-double"\ncalibration = "{stereo_dir}"')
    text = text.replace("width = 160\nheight = 120", f"width = {width}\nheight = {height}")
    path = tmp_path / "robot.toml"
    path.write_text(text)
    loaded = load_config(path)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    return EmulatedRobot(description, config, emulator, can_table=loaded.can_table, cameras=cameras)


def row_error(left: np.ndarray, right: np.ndarray) -> float:
    found = [find_corners(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), BOARD)[0] for img in (left, right)]
    assert found[0] is not None and found[1] is not None
    return float(np.mean(np.abs(found[0][:, 0, 1] - found[1][:, 0, 1])))


def test_serial_head_rectifies_frames_and_reports_the_rectified_model(rendered, stereo_dir, tmp_path):
    name = "pair_000.png"
    probe = serial_robot(tmp_path, stereo_dir)  # only for its clock
    source = FilesSource((rendered[0] / name, rendered[1] / name), probe.clock)
    raw = source.grab()
    robot = serial_robot(tmp_path, stereo_dir, cameras=source)
    assert robot.head.camera_model == load_stereo_model(stereo_dir)
    assert robot.head.camera_model.baseline == pytest.approx(0.06, rel=0.02)
    with robot:
        frame = robot.head.capture()
    # Raw: toe-in and distortion put the same corner on different rows; rectified: the same row.
    raw_error, rectified_error = row_error(raw.left, raw.right), row_error(frame.left, frame.right)
    assert raw_error > 1.0
    assert rectified_error < 0.2
    # Depth from disparity with the reported model agrees with the board's pose seen by the left camera.
    model = robot.head.camera_model
    left, right = (find_corners(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), BOARD)[0] for img in (frame.left,
                                                                                          frame.right))
    disparity = (left[:, 0, 0] - model.left.cx) - (right[:, 0, 0] - model.right.cx)
    depth_stereo = model.left.fx * model.baseline / disparity
    k = np.array([[model.left.fx, 0, model.left.cx], [0, model.left.fy, model.left.cy], [0, 0, 1]])
    ok, rvec, tvec = cv2.solvePnP(BOARD.object_points(), left, k, np.zeros(5))
    assert ok
    depth_pose = (BOARD.object_points() @ cv2.Rodrigues(rvec)[0].T + tvec.ravel())[:, 2]
    assert np.mean(np.abs(depth_stereo / depth_pose - 1)) < 0.02


def test_sim_export_gives_identity_maps_and_the_same_model(tmp_path, capsys):
    from backends.sim.config import load_config as load_sim

    assert run(["export-sim", "--out", str(tmp_path / "sim")]) == 0
    assert "wrote" in capsys.readouterr().out
    description = load_sim(None).description
    ideal = description.camera.model()
    rectifier = StereoRectifier(tmp_path / "sim")
    assert rectifier.model.left == ideal.left and rectifier.model.right == ideal.right
    assert rectifier.model.baseline == pytest.approx(ideal.baseline, rel=1e-12)
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (ideal.left.height, ideal.left.width, 3), dtype=np.uint8)
    left, right = rectifier.rectify(img, img)
    assert np.array_equal(left, img) and np.array_equal(right, img)
    # And the serial backend loaded with it reports the sim's model: one code path for the learner.
    robot = serial_robot(tmp_path, tmp_path / "sim", ideal.left.width, ideal.left.height)
    assert robot.head.camera_model.left == ideal.left
    assert robot.head.camera_model.baseline == pytest.approx(ideal.baseline)


def test_size_mismatch_and_missing_folder_are_one_line_errors(stereo_dir, tmp_path):
    with pytest.raises(ConfigError) as err:
        serial_robot(tmp_path, stereo_dir, 320, 240)
    assert "calibration is for 640x480 images, the cameras capture 320x240" in str(err.value)
    with pytest.raises(ConfigError) as err:
        serial_robot(tmp_path, tmp_path / "nothing")
    assert "no such folder" in str(err.value) and "\n" not in str(err.value)


def test_relative_calibration_folder_is_from_the_config_file(stereo_dir, tmp_path):
    link = tmp_path / "cams"
    link.symlink_to(stereo_dir)
    text = bus_only(standalone(DEFAULT_CONFIG), 'kind = "static-test-double"\ncalibration = "cams"')
    path = tmp_path / "robot.toml"
    path.write_text(text)
    config = load_config(path).serial
    assert config.cameras.calibration == link.resolve()
    assert dataclasses.replace(config.cameras, calibration=None).calibration is None
