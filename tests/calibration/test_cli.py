"""``devlearn calibrate``: a run writes the files; user mistakes are ConfigErrors in one line (exit 2)."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration import cli
from devlearn.app.cli import main
from robot_hal import ConfigError
from robot_hal.camera_info import load_stereo_model, read_camera_info


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="devlearn calibrate")
    cli.add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


def stereo_args(left, right, out, board="9x6", square="0.03") -> list[str]:
    return ["stereo", "--left", str(left), "--right", str(right), "--board", board, "--square", square,
            "--out", str(out)]


def one_line_error(argv: list[str]) -> str:
    with pytest.raises(ConfigError) as err:
        run(argv)
    message = str(err.value)
    assert "\n" not in message
    return message


def test_stereo_writes_camera_infos_and_report(rendered, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(stereo_args(*rendered, out)) == 0
    printed = capsys.readouterr().out
    for label in ("left  RMS", "right RMS", "pair  RMS", "baseline"):
        assert label in printed
    model = load_stereo_model(out)
    assert model.baseline == pytest.approx(0.06, rel=0.02)
    assert read_camera_info(out / "left.yaml").name == "stereo/left"
    report = cv2.imread(str(out / "report.png"))
    assert report is not None and report.shape[1] > 1000


@pytest.mark.parametrize("board", ["9by6", "9x", "", "2x3", "7x7"])
def test_bad_board_string(rendered, tmp_path, board):
    message = one_line_error(stereo_args(*rendered, tmp_path, board=board))
    assert message.startswith("--board")


def test_negative_square(rendered, tmp_path):
    assert "square size must be positive" in one_line_error(stereo_args(*rendered, tmp_path, square="-0.03"))


def test_missing_folder(rendered, tmp_path):
    message = one_line_error(stereo_args(tmp_path / "nope", rendered[1], tmp_path))
    assert message == f"{tmp_path / 'nope'}: left image folder does not exist"


def test_empty_folder(rendered, tmp_path):
    (tmp_path / "empty").mkdir()
    message = one_line_error(stereo_args(rendered[0], tmp_path / "empty", tmp_path))
    assert message.startswith(f"{tmp_path / 'empty'}: no images")


def test_too_few_pairs_says_how_many_and_why(rendered, tmp_path):
    left, right = tmp_path / "left", tmp_path / "right"
    left.mkdir()
    right.mkdir()
    for i in range(3):
        shutil.copy(rendered[0] / f"pair_{i:03d}.png", left)
        shutil.copy(rendered[1] / f"pair_{i:03d}.png", right)
    blank = np.full((480, 640), 100, np.uint8)
    cv2.imwrite(str(left / "pair_003.png"), blank)
    cv2.imwrite(str(right / "pair_003.png"), blank)
    message = one_line_error(stereo_args(left, right, tmp_path / "out"))
    assert "only 3 usable image pairs of 4 (need at least 8)" in message
    assert "1 x board 9x6 not found in either image" in message
    assert not (tmp_path / "out").exists()


def one_line_exit_2(argv: list[str], capsys) -> str:
    assert main(["calibrate", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    return err[0]


@pytest.mark.parametrize("link", [False, True])
def test_the_same_folder_for_both_eyes_is_refused_before_anything_is_written(rendered, tmp_path, capsys, link):
    right = rendered[0]
    if link:  # another name of the same folder
        right = tmp_path / "right"
        right.symlink_to(rendered[0], target_is_directory=True)
    out = tmp_path / "out"
    err = one_line_exit_2(stereo_args(rendered[0], right, out), capsys)
    assert err.endswith("the left and right images are the same folder; give each camera's own")
    assert not out.exists()


def test_a_copy_of_one_eye_as_the_other_is_refused(rendered, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(rendered[0], copy)
    out = tmp_path / "out"
    err = one_line_exit_2(stereo_args(rendered[0], copy, out), capsys)
    assert "mm apart: both folders hold the same camera's images" in err
    assert not out.exists()


def test_swapped_eyes_are_refused_before_anything_is_written(rendered, tmp_path, capsys):
    out = tmp_path / "out"
    err = one_line_exit_2(stereo_args(rendered[1], rendered[0], out), capsys)
    assert "the eyes look swapped: the right camera sits 59" in err and "mm to the left of the left one" in err
    assert not out.exists()


def test_capture_into_one_folder_for_both_eyes_is_refused(tmp_path, capsys):
    shots = tmp_path / "shots"
    err = one_line_exit_2(["stereo", "--capture", "--left", str(shots), "--right", str(shots), "--board", "9x6",
                           "--square", "0.025", "--out", str(tmp_path / "out")], capsys)
    assert "the same folder" in err
    assert not shots.exists() and not (tmp_path / "out").exists()


def test_devlearn_cli_turns_config_errors_into_exit_2(rendered, tmp_path, capsys):
    code = main(["calibrate", *stereo_args(*rendered, tmp_path, board="nine")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err == "devlearn: error: --board 'nine': expected inner corners as COLSxROWS, e.g. 9x6"


def test_synthetic_renders_pairs(tmp_path, capsys):
    out = tmp_path / "shots"
    assert run(["synthetic", "--out", str(out), "--pairs", "2", "--size", "320x240", "--fx", "250",
                "--board", "7x5", "--square", "0.02"]) == 0
    assert sorted(p.name for p in (out / "left").iterdir()) == ["pair_000.png", "pair_001.png"]
    assert cv2.imread(str(out / "right" / "pair_001.png")).shape == (240, 320, 3)
    assert "calibrate stereo --left" in capsys.readouterr().out


@pytest.mark.parametrize("inside", ["", "left"])
def test_synthetic_out_that_is_a_file_is_one_line_and_leaves_it_alone(tmp_path, capsys, inside):
    out = tmp_path / "shots"
    if inside:
        out.mkdir()
    existing = out / inside if inside else out
    existing.write_text("not a folder\n")
    assert main(["calibrate", "synthetic", "--out", str(out), "--pairs", "1", "--size", "320x240"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"devlearn: error: --out {out}: {existing} is a file, not a folder; give a folder to write "
                   "left/ and right/ in"]
    assert existing.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == sorted({"shots", inside} - {""})


@pytest.mark.parametrize("size", ["60000x60000", "8x8", "640"])
def test_an_image_size_out_of_range_is_one_line_before_anything_is_allocated(tmp_path, capsys, size):
    assert main(["calibrate", "synthetic", "--out", str(tmp_path / "shots"), "--size", size]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--size" in err[0] and "16 to 4096" in err[0]
    assert not (tmp_path / "shots").exists()


def test_importing_calibration_pulls_in_no_backend():
    code = ("import sys, argparse, calibration.cli, calibration.stereo, calibration.report, calibration.synthetic; "
            "calibration.cli.add_arguments(argparse.ArgumentParser()); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('backends', 'devlearn')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_calibration_builds_robots_only_through_the_registry():
    """No module of calibration/ imports a backend (or the learner): robots come from create_robot,
    backend tools from backend_tool."""
    import ast

    import calibration

    for path in Path(calibration.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            assert not [n for n in names if n.split(".")[0] in ("backends", "devlearn")], (path.name, names)
