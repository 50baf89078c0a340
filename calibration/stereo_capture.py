"""``devlearn calibrate stereo --capture``: shoot the pairs with the robot's own head, then calibrate.

The robot is only connected (read only, no torque): the HAL's ``head.capture()`` works then, and a
real robot's head can be turned by hand. In simulation the robot is enabled, the head turned and the
arm swung aside so a simulated chessboard can be shown in front of the cameras (``sim_presenter``).

Serial cameras are captured raw: a stereo calibration already in the config is switched off for the
capture, since calibrating rectified frames would calibrate the old calibration.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import tomli_w

from calibration.board import Chessboard
from calibration.capture import BoardPresenter, OperatorPresenter, capture_pairs, save_pairs
from robot_hal import ConfigError, Robot, StereoCameraModel, configfile, create_robot, robot_class

# Simulated captures render at this size unless --resolution says otherwise: TinyRenderer does not
# anti-alias, and at the sim's native 160x120 the corners are too coarse for a 1 % focal length.
SIM_CAPTURE_RESOLUTION = (640, 480)


MAX_SIDE = 4096  # pixels: beyond any camera here, and a 60000x60000 request would allocate 100+ GB


def parse_resolution(text: str | None, option: str = "--resolution") -> tuple[int, int] | None:
    """``WIDTHxHEIGHT`` in pixels, each side 16 to MAX_SIDE; None stays None."""
    if text is None:
        return None
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or not all(16 <= int(side) <= MAX_SIDE for side in match.groups()):
        raise ConfigError(f"{option} {text!r}: expected WIDTHxHEIGHT in pixels (16 to {MAX_SIDE} each), e.g. 640x480")
    return int(match.group(1)), int(match.group(2))


def open_robot(backend: str, config: Path | None, resolution: tuple[int, int] | None, seed: int = 0) -> Robot:
    """The robot to capture with (built through the registry, not connected)."""
    if backend == "sim":
        # Same field of view and baseline, more pixels: the ideal model scales exactly (CameraModel.scaled).
        path = Path(config) if config is not None else robot_class("sim").default_config
        width, height = resolution or SIM_CAPTURE_RESOLUTION
        data = configfile.read_robot_toml(path)
        camera = {**data.get("robot", {}).get("camera", {}), "width": width, "height": height}
        data = configfile.merge(data, {"robot": {"camera": camera}})
        with tempfile.TemporaryDirectory(prefix="devlearn-capture-") as tmp:
            derived = Path(tmp) / path.name
            derived.write_text(tomli_w.dumps(data))
            return create_robot("sim", derived, seed=seed)
    if resolution is not None:
        raise ConfigError(f"--resolution: only the sim backend renders at any size; the {backend} cameras "
                          "capture at [robot.camera] width x height of the config")
    if backend in ("serial", "emulated"):
        # Raw frames: calibrating rectified ones would calibrate the old calibration.
        return create_robot(backend, config, seed=seed, raw_cameras=True)
    return create_robot(backend, config, seed=seed)


def presenter_for(robot: Robot, board: Chessboard, seed: int, period_s: float) -> BoardPresenter:
    if robot.backend == "sim":
        from calibration.sim_presenter import SimBoardPresenter

        return SimBoardPresenter(board, seed=seed)
    return OperatorPresenter(period_s)


def clear_old_pairs(folder: Path) -> int:
    """Remove the ``pair_NNN.png`` files an earlier capture left (only those: they are ours). Other
    images there would be calibrated with the new pairs, so they are refused."""
    from calibration.stereo import IMAGE_SUFFIXES

    removed = 0
    if folder.is_dir():
        others = sorted(p.name for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES
                        and not re.fullmatch(r"pair_\d{3}\.png", p.name))
        if others:
            raise ConfigError(f"{folder}: already holds other images ({others[0]}, ...); captures need an "
                              "empty folder or one of an earlier capture")
        for path in folder.glob("pair_[0-9][0-9][0-9].png"):
            path.unlink()
            removed += 1
    return removed


def capture_to_folders(robot: Robot, board: Chessboard, pairs: int, left_dir: Path, right_dir: Path, *,
                       seed: int = 0, timeout_s: float = 120.0, period_s: float = 0.5,
                       progress=print) -> StereoCameraModel:
    """Connect, capture ``pairs`` pairs into the folders, close. Returns the head's nominal camera model
    (the sim's ideal one, or the model the serial config states), to compare the result with."""
    presenter = presenter_for(robot, board, seed, period_s)
    for folder in (left_dir, right_dir):
        removed = clear_old_pairs(folder)
        if removed:
            progress(f"removed {removed} pairs of an earlier capture from {folder}")
    progress(f"capturing {pairs} pairs of a {board.cols}x{board.rows} board with the {robot.backend} head"
             + ("" if robot.backend == "sim" else ": move the board through the view of both cameras "
                "(tilted, near, far, in the corners)"))
    try:
        robot.connect()
        model = robot.head.camera_model
        result = capture_pairs(robot, board, pairs, presenter, timeout_s=timeout_s, progress=progress)
    finally:
        robot.close()
    save_pairs(result.pairs, left_dir, right_dir)
    progress(f"kept {len(result.pairs)} of {result.attempts} captures in {result.seconds:.1f} s; "
             f"saved to {left_dir} and {right_dir}")
    return model


def compare_lines(nominal: StereoCameraModel, calibration, backend: str) -> list[str]:
    """How the calibration differs from the head's nominal model (the truth, in simulation)."""
    label = "the sim's ideal model (truth)" if backend == "sim" else f"the {backend} config's nominal model"
    f = nominal.left.fx
    lines = [f"compared with {label}: fx {f:.2f} px, baseline {nominal.baseline * 1000:.2f} mm"]
    for side, cam in (("left", calibration.left), ("right", calibration.right)):
        lines.append(f"  {side:<5} fx {cam.fx / f - 1:+.2%}  fy {cam.fy / nominal.left.fy - 1:+.2%}  "
                     f"cx {cam.K[0, 2] - nominal.left.cx:+.2f} px  cy {cam.K[1, 2] - nominal.left.cy:+.2f} px")
    lines.append(f"  baseline {calibration.baseline / nominal.baseline - 1:+.2%}  pair RMS {calibration.rms:.3f} px")
    return lines
