"""``devlearn find-cameras``: every camera OpenCV can open, with its index or path, resolution and frame
rate, one frame of each saved to ``--out``, and the ``[serial.cameras]`` lines to paste into the robot
TOML. Exit 0 when a camera was found; 1 when none was (one line says so), so a script can tell.
The probing is the serial backend's tool (``robot_class("serial").camera_finder()``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from robot_hal import ConfigError, robot_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("cameras"), metavar="DIR",
                        help="folder for one frame of each camera, find-cameras-videoN.png (default: ./cameras)")
    parser.add_argument("--indices", type=int, default=10, metavar="N",
                        help="also try the camera indices 0..N-1 that no /dev/video* names (default: 10)")
    parser.set_defaults(func=run)


def find_cameras(finder, out: Path, say: Callable[[str], None] = print) -> int:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    cameras = finder.find()
    if not cameras:
        say("no camera found (tried /dev/video* and the indices OpenCV knows): plug one in, check `v4l2-ctl "
            "--list-devices`, and that no other program holds it")
        return 1
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"--out {out}: cannot make the folder ({e.strerror})") from None
    for camera in cameras:
        saved = finder.save(camera, out)
        stereo = f": side-by-side stereo, each eye {camera.width // 2}x{camera.height}" if camera.side_by_side else ""
        fps = f"{camera.fps:.0f} fps" if camera.fps > 0 else "fps unknown"
        say(f"{camera.label}: {camera.width}x{camera.height}, {fps}{stereo}; frame saved to {saved}")
        if camera.by_id:
            say(f"    stable name: {camera.by_id}")
    lines = finder.config_lines(cameras)
    if lines:
        say("\npaste into your robot TOML ([robot.camera] width and height are what frames are resized to):")
        for line in lines:
            say(f"  {line}")
    else:
        say("\nonly one camera of each resolution: a stereo head needs two alike, or one side-by-side device")
    return 0


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.indices <= 64:
        raise ConfigError(f"--indices {args.indices}: expected 0..64")
    return find_cameras(robot_class("serial").camera_finder(indices=args.indices), args.out)
