"""``calibrate stereo --capture``: pairs from the robot's own head through the HAL, then the calibration.

In simulation a chessboard is shown to the head at varied poses; the result must recover the sim's
ideal camera model (focal length within 1 %, baseline within 2 %, RMS below 0.5 px), as issue 5 asks.
"""

from __future__ import annotations

import argparse
import contextlib
import io

import numpy as np
import pytest

from calibration import cli
from calibration.board import Chessboard
from calibration.capture import BoardPresenter, capture_pairs
from calibration.stereo_capture import open_robot
from devlearn.app.cli import main
from robot_hal import ConfigError
from robot_hal.camera_info import load_stereo_model, read_camera_info

PAIRS = 10
RESOLUTION = "320x240"  # 2x the sim's native size: quick to render, fine enough for the corners


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="devlearn calibrate")
    cli.add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def captured(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture")
    argv = ["stereo", "--capture", "--backend", "sim", "--pairs", str(PAIRS), "--min-pairs", "8",
            "--resolution", RESOLUTION, "--board", "9x6", "--square", "0.025", "--out", str(out)]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert run(argv) == 0
    return out, printed.getvalue()


def test_sim_capture_recovers_the_ideal_camera_model(captured):
    from backends.sim.config import load_config

    captured, _ = captured

    description = load_config(None).description
    truth = description.camera.model().left.scaled(320, 240)
    baseline = description.camera.model().baseline
    left, right = read_camera_info(captured / "left.yaml"), read_camera_info(captured / "right.yaml")
    for info in (left, right):
        assert (info.width, info.height) == (320, 240)
        assert info.K[0] == pytest.approx(truth.fx, rel=0.01)
        assert info.K[4] == pytest.approx(truth.fy, rel=0.01)
        # Within 1 % of the width: the sim's cameras are noisy (the left eye 1.2 and 2.2 px off at
        # seed 0), as a real calibration from this few views is.
        assert info.K[2] == pytest.approx(truth.cx, abs=3.2) and info.K[5] == pytest.approx(truth.cy, abs=3.2)
        assert np.all(np.abs(info.D[:2]) < 0.05)  # an ideal pinhole: almost no distortion found
    model = load_stereo_model(captured)
    assert model.baseline == pytest.approx(baseline, rel=0.02)
    assert sorted(p.name for p in (captured / "capture" / "left").iterdir()) == \
        [f"pair_{i:03d}.png" for i in range(PAIRS)]
    assert (captured / "report.png").is_file()


def test_capture_prints_the_running_count_rms_and_comparison(captured):
    _, printed = captured
    for i in range(1, PAIRS + 1):
        assert f"pair {i}/{PAIRS} " in printed
    for label in ("left  RMS ", "right RMS ", "pair  RMS "):
        assert float(printed.split(label)[1].split()[0]) < 0.5
    assert "compared with the sim's ideal model (truth)" in printed


class EmptyView(BoardPresenter):
    """Nobody holds a board up."""

    max_attempts = 3

    def next_view(self, attempt, kept):
        pass


def test_no_board_in_view_is_one_line_error():
    robot = open_robot("sim", None, (160, 120))
    robot.connect()
    try:
        with pytest.raises(ConfigError) as err:
            capture_pairs(robot, Chessboard(9, 6, 0.025), 5, EmptyView(), progress=lambda line: None)
    finally:
        robot.close()
    message = str(err.value)
    assert "only 0 of 5 pairs showed the board in both images after 3 captures" in message
    assert "\n" not in message


def test_wrong_board_size_says_check_board():
    """A 9x6 board in view, --board 7x5 asked for: the detector finds part of it, which is refused."""
    from calibration.sim_presenter import SimBoardPresenter

    robot = open_robot("sim", None, (320, 240))
    robot.connect()
    try:
        with pytest.raises(ConfigError) as err:
            capture_pairs(robot, Chessboard(7, 5, 0.025), 5,
                          SimBoardPresenter(Chessboard(9, 6, 0.025), max_attempts=4), progress=lambda line: None)
    finally:
        robot.close()
    message = str(err.value)
    assert "only 0 of 5 pairs" in message and "check --board" in message and "\n" not in message


@pytest.mark.parametrize(("extra", "message"), [
    (["--resolution", "10x10"], "--resolution '10x10': expected WIDTHxHEIGHT"),
    (["--pairs", "4"], "--pairs 4: fewer than --min-pairs 8"),
    (["--backend", "serial", "--resolution", "640x480"], "--resolution: only the sim backend renders"),
])
def test_capture_option_mistakes(tmp_path, capsys, extra, message):
    code = main(["calibrate", "stereo", "--capture", "--board", "9x6", "--square", "0.025", "--out",
                 str(tmp_path), *extra])
    assert code == 2
    assert message in capsys.readouterr().err


def test_folders_are_required_without_capture(tmp_path, capsys):
    assert main(["calibrate", "stereo", "--board", "9x6", "--square", "0.03", "--out", str(tmp_path)]) == 2
    assert "give --left DIR and --right DIR, or --capture" in capsys.readouterr().err


def test_serial_capture_without_cameras_is_a_one_line_error(tmp_path, capsys):
    """The emulated robot's static test pattern shows no board: the capture times out, saying so."""
    code = main(["calibrate", "stereo", "--capture", "--backend", "emulated", "--pairs", "8", "--timeout", "0.5",
                 "--period", "0.05", "--board", "9x6", "--square", "0.025", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "stereo capture on the emulated robot: only 0 of 8 pairs" in err and "in 0.5 s" in err


def test_missing_camera_device_is_one_line(tmp_path, capsys):
    from backends.emulated import DEFAULT_CONFIG

    config = tmp_path / "robot.toml"
    cameras = 'kind = "opencv"\nleft = "/dev/video97"\nright = "/dev/video98"'
    text = DEFAULT_CONFIG.read_text().replace('world = "twin"', 'world = "none"')
    config.write_text(text.replace('kind = "static-test-double"', cameras, 1))
    code = main(["calibrate", "stereo", "--capture", "--backend", "emulated", "--config", str(config),
                 "--board", "9x6", "--square", "0.025", "--out", str(tmp_path / "out")])
    assert code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("devlearn: HalConnectionError: camera '/dev/video97': cannot open") and "\n" not in err


def test_capture_refuses_a_folder_of_other_images(tmp_path, capsys):
    left = tmp_path / "mine"
    left.mkdir()
    (left / "holiday.jpg").write_bytes(b"not really")
    code = main(["calibrate", "stereo", "--capture", "--left", str(left), "--board", "9x6", "--square", "0.025",
                 "--resolution", "160x120", "--out", str(tmp_path / "out")])
    assert code == 2
    assert f"{left}: already holds other images (holiday.jpg, ...)" in capsys.readouterr().err
