"""``devlearn check``: connect, run the conformance checker on the live robot, print what it has."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from devlearn.app.options import add_robot_arguments, robot_options
from devlearn.learning.hand import configured_colour
from devlearn.perception.vision import BallDetector
from robot_hal import PAPER_NAMES, check_robot, create_robot


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robot_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    console = Console()
    robot = create_robot(args.backend, args.config, seed=args.seed, **robot_options(args))
    with robot:
        report = check_robot(robot)
        robot.go_home()
        frame = robot.head.capture()
        model = robot.head.camera_model

    devices = Table(title=f"{robot.name} ({args.backend})")
    for col in ("device", "joint", "paper", "lower", "upper", "max step", "max velocity", "unit"):
        devices.add_column(col)
    for device, group in (("head", robot.head), ("arm", robot.arm), ("wheels", robot.base)):
        unit = "rad/s (limits), rad (step)" if device == "wheels" else "rad"
        for name, s in group.specs.items():
            numbers = (f"{v:.3f}" for v in (s.lower, s.upper, s.max_step, s.max_velocity))
            devices.add_row(device, name, PAPER_NAMES.get(name, name), *numbers, unit)
    console.print(devices)

    checks = Table(title=f"conformance: {report.summary()}")
    for col in ("check", "result", "detail"):
        checks.add_column(col)
    for c in report.checks:
        checks.add_row(c.name, "[green]pass[/]" if c.passed else "[red]FAIL[/]", c.detail)
    console.print(checks)

    w, h = frame.resolution
    yellow = int(((frame.left[..., 0] > 150) & (frame.left[..., 1] > 150) & (frame.left[..., 2] < 100)).sum())
    console.print(f"stereo frame: {w}x{h} RGB x2, stamps {frame.stamp_left:.3f}/{frame.stamp_right:.3f} s, "
                  f"head pan {frame.head['pan']:+.3f} tilt {frame.head['tilt']:+.3f} rad, "
                  f"fx {model.left.fx:.1f} px, baseline {model.baseline:.3f} m, "
                  f"mean intensity {frame.left.mean():.1f}/{frame.right.mean():.1f}, yellow pixels (left) {yellow}")
    _report_marker(console, robot.description.marker, frame)
    return 0 if report.ok else 1


def _report_marker(console: Console, marker, frame) -> None:
    """Whether both eyes see the hand marker at the home pose, in its configured colour. Said, not
    failed: the open loop, the paper's, needs no marker."""
    if marker is None:
        console.print("hand marker: none configured ([robot.marker]); grasps stay open loop")
        return
    detector = BallDetector(colour=configured_colour(marker))
    seen = [detector.detect(image) for image in (frame.left, frame.right)]
    if None in seen:
        eyes = " and ".join(side for side, d in zip(("left", "right"), seen, strict=True) if d is None)
        console.print(f"[yellow]hand marker: not seen by the {eyes} eye at the home pose[/]: check it is fixed "
                      f"where robot.marker says and lit (docs/hardware.md, 'The hand marker'); until then "
                      f"evaluate --loop closed stops with one line")
        return
    console.print("hand marker: seen by both eyes at the home pose, " + ", ".join(
        f"{side} {d.area:.0f} px at ({d.u:.0f}, {d.v:.0f})" for side, d in zip(("left", "right"), seen, strict=True)))
