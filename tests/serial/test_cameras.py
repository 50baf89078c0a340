"""Camera sources: OpenCV (fed from video files, which VideoCapture opens like devices), the test
double, and the head pairing a capture with the joint state read closest in time."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from backends.emulated import EmulatedRobot
from backends.serial import OpenCVStereoSource, StaticCameraSource, StereoImages
from backends.serial.cameras import CameraSource
from robot_hal import WallClock


def write_video(path, frames_bgr, fps=30):
    h, w = frames_bgr[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert writer.isOpened()
    for f in frames_bgr:
        writer.write(f)
    writer.release()


def solid(bgr, w=160, h=120, n=5):
    frame = np.zeros((h, w, 3), np.uint8)
    frame[:] = bgr
    return [frame.copy() for _ in range(n)]


def test_two_devices_give_rgb_images_at_the_configured_size(tmp_path):
    left, right = tmp_path / "left.avi", tmp_path / "right.avi"
    write_video(left, solid((255, 0, 0), 320, 240))  # blue in BGR
    write_video(right, solid((0, 0, 255), 320, 240))  # red
    source = OpenCVStereoSource(str(left), str(right), 160, 120, WallClock(), flush=0)
    source.open()
    try:
        images = source.grab()
    finally:
        source.close()
    assert images.left.shape == images.right.shape == (120, 160, 3)
    assert images.left.dtype == np.uint8
    assert images.left[60, 80, 2] > 200 and images.left[60, 80, 0] < 50  # blue, now RGB
    assert images.right[60, 80, 0] > 200 and images.right[60, 80, 2] < 50
    assert images.stamp_left <= images.stamp_right


def test_side_by_side_device_is_split_in_halves(tmp_path):
    frame = np.zeros((120, 320, 3), np.uint8)
    frame[:, :160] = (0, 255, 0)
    frame[:, 160:] = (255, 255, 255)
    path = tmp_path / "sbs.avi"
    write_video(path, [frame] * 4)
    source = OpenCVStereoSource(str(path), None, 160, 120, WallClock(), side_by_side=True)
    source.open()
    images = source.grab()
    source.close()
    assert images.left.shape == (120, 160, 3)
    assert images.left[60, 80, 1] > 200 and images.left[60, 80, 0] < 50
    assert images.right[60, 80].min() > 200


def test_missing_device_is_a_connection_error():
    from robot_hal import HalConnectionError

    source = OpenCVStereoSource("/nonexistent/cam.avi", "/nonexistent/cam2.avi", 160, 120, WallClock())
    with pytest.raises(HalConnectionError, match="cannot open"):
        source.open()


def test_static_test_double_is_deterministic():
    a = StaticCameraSource(160, 120, WallClock()).grab()
    b = StaticCameraSource(160, 120, WallClock()).grab()
    assert np.array_equal(a.left, b.left) and not np.array_equal(a.left, a.right)
    yellow = (a.left[..., 0] > 150) & (a.left[..., 1] > 150) & (a.left[..., 2] < 100)
    assert yellow.sum() > 100


class SlowCamera(CameraSource):
    """Test double: exposes for 40 ms and stamps at the end, like a camera whose frame lands late."""

    def __init__(self, width, height, clock):
        super().__init__(width, height, clock)
        self.seen = []

    def grab(self, head=None) -> StereoImages:
        self.seen.append(head)
        time.sleep(0.04)
        now = self.clock.now()
        img = np.zeros((self.height, self.width, 3), np.uint8)
        return StereoImages(img, img.copy(), now, now)


def test_capture_pairs_the_head_state_read_closest_to_the_frame():
    clock = WallClock()
    robot = EmulatedRobot.from_config(None, clock=clock, cameras=SlowCamera(160, 120, clock))
    with robot:
        robot.head.command({"pan": 0.6})  # 3 rad/s: the head moves ~0.12 rad during the exposure
        start = robot.head.read()["pan"]
        reads = robot.chain.reads
        frame = robot.head.capture()
        # Before the grab: the read above while still fresh (a busy machine may be slower); after: a new one.
        fresh_before = robot.chain.reads - reads == 2
        assert robot.chain.reads - reads in (1, 2)
        later = robot.head.read()["pan"]
        # The frame is stamped at the end of the exposure: the read after the grab is the closer one.
        assert frame.head["pan"] - start > 0.05
        assert frame.head["pan"] <= later
        # The grab was given the state read before it: the cached one, or a new read if that had aged.
        before = robot.cameras.seen[-1]["pan"]
        if fresh_before:
            assert start <= before < frame.head["pan"]
        else:
            assert before == pytest.approx(start)


def test_a_frozen_camera_is_a_device_fault():
    """A live camera that keeps returning its last buffer while the head turns: one line naming it,
    no misleading 'could not fixate' minutes later. A still scene with a still head is not frozen;
    one eye freezing while the other runs is found too."""
    import dataclasses

    from backends.emulated import DEFAULT_CONFIG, load_config
    from robot_hal import DeviceFaultError

    class FrozenCamera(CameraSource):
        """Both eyes stuck, or (``right_only``) the right one stuck and the left seeing the head turn."""

        def __init__(self, width, height, clock, right_only=False):
            super().__init__(width, height, clock)
            self.right_only = right_only
            self.grabs = 0

        def grab(self, head=None):
            self.grabs += 1
            stuck = np.full((self.height, self.width, 3), 90, np.uint8)
            left = np.full_like(stuck, self.grabs % 200) if self.right_only else stuck
            return StereoImages(left, stuck, self.clock.now(), self.clock.now())

    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    for right_only, name in ((False, "left and right cameras"), (True, "right camera")):
        robot = EmulatedRobot(description, config, dataclasses.replace(emulator, world="none"))
        robot.head.cameras = FrozenCamera(160, 120, robot.clock, right_only)
        with robot:
            for _ in range(8):
                robot.head.capture()  # the head still: the same frame is no fault
            with pytest.raises(DeviceFaultError, match=rf"^{name}: the same frame \d+ times while the head turned"):
                for k in range(10):
                    robot.head.move({"pan": 0.1 * (k + 1)}, timeout=1.0)
                    robot.head.capture()


def test_cameras_are_named_as_a_user_finds_them():
    clock = WallClock()
    assert OpenCVStereoSource(0, 2, 160, 120, clock).describe(("right",)) == "right camera 2"
    assert OpenCVStereoSource("/dev/video4", None, 160, 120, clock, side_by_side=True).describe(
        ("left", "right")) == "left and right half of camera '/dev/video4'"
