"""``devlearn calibrate``: one subcommand per calibration target.

``stereo`` calibrates the camera pair from chessboard shots; ``synthetic`` renders such shots with a
known camera model, to check the pipeline (and a setup) against ground truth; ``stereo --capture``
shoots the pairs with the robot's own head first. ``servos`` records each servo's zero, direction
and range; ``export-sim`` writes the simulator's ideal camera model in the same camera_info files.
Errors a user can fix raise ``robot_hal.ConfigError``; devlearn's CLI prints them in one line, exit 2.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from devlearn_config import shipped

from robot_hal import CameraModel, ConfigError

DEFAULT_OUT = Path("config/stereo")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    _add_stereo(targets)
    _add_synthetic(targets)
    from calibration.servo_cli import add_servos

    add_servos(targets)
    _add_export_sim(targets)


def run(args: argparse.Namespace) -> int:
    return int(args.func(args) or 0)


def _add_board_arguments(p: argparse.ArgumentParser, required: bool) -> None:
    p.add_argument("--board", required=required, default=None if required else "9x6", metavar="COLSxROWS",
                   help="inner corners of the chessboard, e.g. 9x6 for a board of 10x7 squares")
    p.add_argument("--square", type=float, required=required, default=None if required else 0.03,
                   metavar="METRES", help="side of one square in metres, e.g. 0.025")


def _add_stereo(targets) -> None:
    p = targets.add_parser("stereo", help="calibrate the stereo cameras from chessboard image pairs",
                           description="Calibrate both cameras and the pair from chessboard shots; writes "
                                       "left.yaml and right.yaml (ROS camera_info) and report.png.")
    p.add_argument("--left", type=Path, metavar="DIR",
                   help="folder of left-camera images (with --capture: where the captures go; default "
                        "OUT/capture/left)")
    p.add_argument("--right", type=Path, metavar="DIR",
                   help="folder of right-camera images, paired with the left ones by name or number")
    _add_board_arguments(p, required=True)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help="where left.yaml, right.yaml and report.png go (default: %(default)s)")
    p.add_argument("--name", default="stereo", help="camera_name prefix in the files (default: %(default)s)")
    p.add_argument("--min-pairs", type=int, default=8,
                   help="fewest usable pairs accepted (default: %(default)s)")
    p.add_argument("--alpha", type=float, default=0.0,
                   help="rectification scaling: 0 keeps only valid pixels, 1 keeps every source pixel "
                        "(default: %(default)s)")
    p.add_argument("--k3", action="store_true", help="also fit the third radial coefficient (wide lenses)")
    p.add_argument("--no-report", action="store_true", help="skip report.png")
    capture = p.add_argument_group("capture with the robot's own head")
    capture.add_argument("--capture", action="store_true",
                         help="take the pairs with the robot's cameras first, whenever both see the board")
    capture.add_argument("--backend", default="sim", choices=("sim", "emulated", "serial"),
                         help="robot to capture with (default: %(default)s; sim shows it a chessboard; serial "
                              "is the real robot, with --config)")
    capture.add_argument("--config", type=Path, default=None, metavar="FILE",
                         help="robot TOML (default: the backend's shipped one)")
    capture.add_argument("--pairs", type=int, default=15, help="pairs to capture (default: %(default)s)")
    capture.add_argument("--timeout", type=float, default=180.0, metavar="S",
                         help="give up after this many seconds (default: %(default)s)")
    capture.add_argument("--period", type=float, default=0.5, metavar="S",
                         help="serial, emulated: seconds between captures, to move the board (default: %(default)s)")
    capture.add_argument("--resolution", default=None, metavar="WxH",
                         help="sim only: render the captures at this size (default: 640x480; same field "
                              "of view, so the model scales to the native size)")
    capture.add_argument("--seed", type=int, default=0, help="sim: seed of the board poses (default: 0)")
    p.set_defaults(func=run_stereo)


def run_stereo(args: argparse.Namespace) -> int:
    # Imported here so that `devlearn calibrate --help` stays quick.
    from calibration.board import parse_board
    from calibration.report import write_outputs
    from calibration.stereo import calibrate_folders, require_two_folders

    board = parse_board(args.board, args.square)
    if args.min_pairs < 3:
        raise ConfigError(f"--min-pairs {args.min_pairs}: need at least 3 pairs to calibrate")
    if not 0.0 <= args.alpha <= 1.0:
        raise ConfigError(f"--alpha {args.alpha}: expected a value between 0 and 1")
    start = time.monotonic()
    nominal = None
    if args.capture:
        from calibration.stereo_capture import capture_to_folders, open_robot, parse_resolution

        if args.pairs < args.min_pairs:
            raise ConfigError(f"--pairs {args.pairs}: fewer than --min-pairs {args.min_pairs}")
        left = args.left or args.out / "capture" / "left"
        right = args.right or args.out / "capture" / "right"
        require_two_folders(left, right)  # before the robot moves: the second eye would overwrite the first
        robot = open_robot(args.backend, args.config, parse_resolution(args.resolution), args.seed)
        nominal = capture_to_folders(robot, board, args.pairs, left, right, seed=args.seed,
                                     timeout_s=args.timeout, period_s=args.period)
    elif args.left is None or args.right is None:
        raise ConfigError("calibrate stereo: give --left DIR and --right DIR, or --capture")
    else:
        left, right = args.left, args.right
    result = calibrate_folders(left, right, board, min_pairs=args.min_pairs, fix_k3=not args.k3,
                               alpha=args.alpha)
    for line in result.summary():
        print(line)
    if nominal is not None:
        from calibration.stereo_capture import compare_lines

        for line in compare_lines(nominal, result, args.backend):
            print(line)
    for warning in result.warnings:
        print(f"warning: {warning}")
    for path in write_outputs(args.out, result, args.name, report=not args.no_report):
        print(f"wrote {path}")
    print(f"done in {time.monotonic() - start:.1f} s")
    return 0


def _size(text: str) -> tuple[int, int]:
    from calibration.stereo_capture import parse_resolution

    return parse_resolution(text, "--size")


def _add_synthetic(targets) -> None:
    p = targets.add_parser("synthetic", help="render chessboard pairs with a known camera model",
                           description="Render stereo chessboard pairs (left/ and right/ under --out) "
                                       "with known intrinsics, distortion and baseline, to check "
                                       "`calibrate stereo`.")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="folder to create left/ and right/ in")
    _add_board_arguments(p, required=False)
    p.add_argument("--pairs", type=int, default=15, help="number of board poses (default: %(default)s)")
    p.add_argument("--size", default="640x480", metavar="WxH", help="image size (default: %(default)s)")
    p.add_argument("--fx", type=float, default=500.0,
                   help="focal length of both cameras, px (default: %(default)s)")
    p.add_argument("--k1", type=float, default=-0.1, help="radial distortion k1 (default: %(default)s)")
    p.add_argument("--baseline", type=float, default=0.06,
                   help="metres between the cameras (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the poses (default: %(default)s)")
    p.set_defaults(func=run_synthetic)


def run_synthetic(args: argparse.Namespace) -> int:
    from calibration.board import parse_board
    from calibration.synthetic import RenderSettings, StereoRig, render_pairs, write_pairs

    board = parse_board(args.board, args.square)
    w, h = _size(args.size)
    if args.pairs < 1 or args.fx <= 0 or args.baseline <= 0:
        raise ConfigError("--pairs, --fx and --baseline must be positive")
    _require_folder(args.out, "--out")
    distortion = (args.k1, 0.0, 0.0, 0.0, 0.0)
    cam = CameraModel(w, h, args.fx, args.fx, (w - 1) / 2, (h - 1) / 2, distortion)
    rig = StereoRig(cam, cam, args.baseline)
    try:
        pairs = render_pairs(rig, board, args.pairs, RenderSettings(seed=args.seed))
    except RuntimeError as e:
        raise ConfigError(f"--board {args.board} --square {args.square}: {e}") from None
    left, right = write_pairs(args.out, pairs)
    print(f"wrote {len(pairs)} pairs to {left} and {right}")
    print(f"truth: {w}x{h}, fx = fy = {args.fx:g} px, k1 {args.k1:g}, baseline {args.baseline:g} m, "
          f"rotation left->right {rig.rotation} rad (Rodrigues)")
    print(f"check: devlearn calibrate stereo --left {left} --right {right} --board {board.cols}x{board.rows} "
          f"--square {board.square:g}")
    return 0


def _require_folder(path: Path, option: str) -> None:
    """Refuse a path that exists but is not a folder, before anything is rendered or written."""
    for part in (path, path / "left", path / "right"):
        if part.exists() and not part.is_dir():
            raise ConfigError(f"{option} {path}: {part} is a file, not a folder; give a folder to write "
                              "left/ and right/ in")


def _add_export_sim(targets) -> None:
    p = targets.add_parser("export-sim", help="write the simulator's ideal camera model as camera_info files",
                           description="Write left.yaml and right.yaml (ROS camera_info) of the sim's ideal "
                                       "rectified stereo pair, so tools and the serial backend's rectifier "
                                       "read the same format on both backends.")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="sim robot TOML (default: config/sim.toml)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for left.yaml and right.yaml")
    p.add_argument("--name", default="sim", help="camera_name prefix in the files (default: %(default)s)")
    p.set_defaults(func=run_export_sim)


def run_export_sim(args: argparse.Namespace) -> int:
    from robot_hal import RobotDescription
    from robot_hal.camera_info import save_stereo_model
    from robot_hal.configfile import load

    # Only the [robot] table is needed: the sim cameras are the description's ideal pinholes.
    path = args.config if args.config is not None else shipped("sim.toml")
    description = load(RobotDescription, Path(path), section="robot")
    model = description.camera.model()
    for written in save_stereo_model(args.out, model, args.name):
        print(f"wrote {written}")
    print(f"{model.left.width}x{model.left.height}, f {model.left.fx:.3f} px, baseline {model.baseline:g} m")
    return 0
