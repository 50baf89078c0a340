"""``devlearn find-cameras`` with a fake capture factory (no camera on this machine): what opens, its
size and rate, the frames saved, a side-by-side device recognised, the [serial.cameras] lines."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from backends.serial.config import CameraSourceConfig
from devlearn.app.cli import main
from devlearn.app.find_cameras import find_cameras
from robot_hal import ConfigError, robot_class
from robot_hal.configfile import build


class FakeCapture:
    """cv2.VideoCapture's surface: ``sizes`` maps device -> (width, height), None: opens, no frames."""

    def __init__(self, device, sizes):
        self.device, self.size = device, sizes.get(device, "absent")

    def isOpened(self):  # noqa: N802 - OpenCV's name
        return self.size != "absent"

    def read(self):
        if self.size in ("absent", None):
            return False, None
        w, h = self.size
        return True, np.full((h, w, 3), 40 * (1 + self.device % 5), np.uint8)

    def get(self, prop):
        return 30.0

    def release(self):
        pass


def finder(tmp_path, sizes, videos=(), by_id=None):
    dev = tmp_path / "dev"
    (dev / "v4l" / "by-id").mkdir(parents=True)
    for n in videos:
        (dev / f"video{n}").touch()
    if by_id is not None:
        (dev / "v4l" / "by-id" / "usb-Cam_Left-video-index0").symlink_to(dev / f"video{by_id}")
    return robot_class("serial").camera_finder(lambda device: FakeCapture(device, sizes), dev=dev, indices=4)


def run(f, out):
    lines = []
    code = find_cameras(f, out, lines.append)
    return code, "\n".join(lines)


def pasted(text: str) -> CameraSourceConfig:
    """The [serial.cameras] lines printed, read as the serial backend reads them."""
    block = "\n".join(line.strip() for line in text.split("paste into", 1)[1].splitlines()[1:])
    return build(CameraSourceConfig, tomllib.loads(block)["serial"]["cameras"], source="<printed>",
                 key="serial.cameras")


def test_two_cameras_are_listed_saved_and_configured_as_left_and_right(tmp_path):
    # video0 and video1 (video1 has a metadata node, video2, that opens without frames); index 3 has no file.
    f = finder(tmp_path, {0: (640, 480), 1: (640, 480), 2: None}, videos=(0, 1, 2), by_id=0)
    code, text = run(f, tmp_path / "out")
    assert code == 0
    assert f"index 0 ({tmp_path}/dev/video0): 640x480, 30 fps" in text and "index 1" in text
    assert "index 2" not in text and "stable name:" in text
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["find-cameras-video0.png",
                                                                    "find-cameras-video1.png"]
    config = pasted(text)
    assert config.left == str(tmp_path / "dev" / "v4l" / "by-id" / "usb-Cam_Left-video-index0")
    assert config.right == 1 and not config.side_by_side


@pytest.mark.parametrize("size", [(2560, 960), (2560, 720), (1280, 480)])  # two 4:3 or 16:9 eyes side by side
def test_a_side_by_side_stereo_device_is_recognised(tmp_path, size):
    code, text = run(finder(tmp_path, {0: size}, videos=(0,)), tmp_path / "out")
    assert code == 0 and f"side-by-side stereo, each eye {size[0] // 2}x{size[1]}" in text
    config = pasted(text)
    assert config.side_by_side and config.left == 0


def test_one_ordinary_camera_is_listed_with_no_lines_to_paste(tmp_path):
    code, text = run(finder(tmp_path, {3: (1280, 720)}), tmp_path / "out")  # index 3: no /dev/video3 file
    assert code == 0 and "index 3: 1280x720" in text and "side-by-side stereo" not in text
    assert "paste into" not in text and "a stereo head needs two alike" in text


def test_no_camera_is_one_line_and_exit_1(tmp_path):
    code, text = run(finder(tmp_path, {}), tmp_path / "out")
    assert code == 1 and text.startswith("no camera found") and "\n" not in text
    assert not (tmp_path / "out").exists()


def test_an_out_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "out").write_text("mine")
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        run(finder(tmp_path, {0: (640, 480)}), tmp_path / "out")
    assert (tmp_path / "out").read_text() == "mine"


def test_cli_refuses_a_bad_index_count_in_one_line(capsys):
    assert main(["find-cameras", "--indices", "-1"]) == 2
    assert "--indices -1: expected 0..64" in capsys.readouterr().err
