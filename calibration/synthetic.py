"""Stereo chessboard images rendered with a known camera model, to check the calibration end to end.

Each pixel is traced back through the lens: the distorted pixel grid is undistorted once per camera
into viewing rays, each ray is intersected with the board plane, and the board colour at the hit
point is sampled (on a supersampled grid, then area-averaged, so edges are anti-aliased). This
renders the plumb_bob distortion exactly as OpenCV models it, unlike a homography warp.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calibration.board import Chessboard
from robot_hal import CameraModel, ConfigError

# White paper around the outer squares, in squares.
PAPER_MARGIN = 0.5


@dataclass(frozen=True)
class StereoRig:
    """The ground truth: two raw cameras and where the right one sits in the left camera's frame."""

    left: CameraModel = CameraModel(640, 480, 500.0, 500.0, 319.5, 239.5, (-0.1, 0.0, 0.0, 0.0, 0.0))
    right: CameraModel = CameraModel(640, 480, 505.0, 505.0, 322.0, 241.0, (-0.1, 0.0, 0.0, 0.0, 0.0))
    # Optical centre of the right camera along the left camera's +x (metres).
    baseline: float = 0.06
    # Rotation left -> right camera (Rodrigues vector, rad): a slight toe-in, so rectification has work to do.
    rotation: tuple[float, float, float] = (0.004, -0.012, 0.003)

    @property
    def R(self) -> np.ndarray:
        return cv2.Rodrigues(np.array(self.rotation, dtype=float))[0]

    @property
    def T(self) -> np.ndarray:
        """Translation of ``X_right = R X_left + T``."""
        return -self.R @ np.array([self.baseline, 0.0, 0.0])


@dataclass(frozen=True)
class RenderSettings:
    supersample: int = 2
    blur_sigma: float = 0.6  # pixels, a slightly soft lens
    noise_sigma: float = 2.0  # grey levels of sensor noise
    # How wide the board appears, as fractions of the image width (sets the distance range), and tilts (rad).
    apparent_width: tuple[float, float] = (0.4, 0.8)
    max_tilt: float = 0.6
    max_roll: float = 0.4
    margin_px: float = 4.0  # the whole printed board stays this far inside both images
    seed: int = 0


def _intrinsics(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    k = np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]], dtype=float)
    return k, np.array(cam.distortion, dtype=float)


def ray_map(cam: CameraModel, supersample: int) -> np.ndarray:
    """Normalised ray (x, y) of every sub-pixel of the raw image, shape (H*s, W*s, 2)."""
    s = supersample
    u = (np.arange(cam.width * s) + 0.5) / s - 0.5
    v = (np.arange(cam.height * s) + 0.5) / s - 0.5
    grid = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 1, 2)
    k, d = _intrinsics(cam)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    rays = cv2.undistortPoints(grid, k, d, criteria=criteria)
    return rays.reshape(cam.height * s, cam.width * s, 2).astype(np.float32)


def _background(cam: CameraModel, supersample: int, rng: np.random.Generator) -> np.ndarray:
    """A smooth, textured mid-grey wall: no chessboard-like structure for the detector to latch on to."""
    coarse = rng.uniform(70, 170, size=(6, 8)).astype(np.float32)
    size = (cam.width * supersample, cam.height * supersample)
    return cv2.resize(coarse, size, interpolation=cv2.INTER_CUBIC)


def board_reflectance(u: np.ndarray, v: np.ndarray, board: Chessboard) -> np.ndarray:
    """Grey level on the printed board at board coordinates (m); NaN off the paper.

    Squares span one square beyond the outer inner corners; a white margin of PAPER_MARGIN squares
    surrounds them, as the detector expects.
    """
    s = board.square
    qx, qy = np.floor(u / s).astype(np.int64), np.floor(v / s).astype(np.int64)
    squares = (qx >= -1) & (qx <= board.cols - 1) & (qy >= -1) & (qy <= board.rows - 1)
    m = s * (1 + PAPER_MARGIN)
    paper = (u >= -m) & (u <= (board.cols - 1) * s + m) & (v >= -m) & (v <= (board.rows - 1) * s + m)
    out = np.full(u.shape, np.nan, dtype=np.float32)
    out[paper] = 235.0
    out[squares & ((qx + qy) % 2 == 0)] = 25.0
    return out


def render_view(rays: np.ndarray, cam: CameraModel, board: Chessboard, R: np.ndarray, t: np.ndarray,
                background: np.ndarray, settings: RenderSettings, rng: np.random.Generator) -> np.ndarray:
    """One grey image of the board at pose (R, t) in this camera's frame (``X_cam = R X_board + t``).

    ``rays`` comes from :func:`ray_map`, ``background`` is a supersampled float32 image of the same size.
    """
    x, y = rays[..., 0], rays[..., 1]
    n = R[:, 2].astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.float32(n @ t) / (n[0] * x + n[1] * y + n[2])
    # Board coordinates of the hit point: R^T (depth * ray - t).
    hx, hy, hz = x * depth - np.float32(t[0]), y * depth - np.float32(t[1]), depth - np.float32(t[2])
    u = hx * np.float32(R[0, 0]) + hy * np.float32(R[1, 0]) + hz * np.float32(R[2, 0])
    v = hx * np.float32(R[0, 1]) + hy * np.float32(R[1, 1]) + hz * np.float32(R[2, 1])
    grey = board_reflectance(u, v, board)
    grey[~(depth > 0)] = np.nan
    grey = np.where(np.isnan(grey), background, grey)
    img = cv2.resize(grey, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
    if settings.blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), settings.blur_sigma)
    img = img + rng.normal(0.0, settings.noise_sigma, img.shape).astype(np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _paper_outline(board: Chessboard) -> np.ndarray:
    s = board.square
    m = s * (1 + PAPER_MARGIN)
    x0, y0, x1, y1 = -m, -m, (board.cols - 1) * s + m, (board.rows - 1) * s + m
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=float)


def random_pose(rig: StereoRig, board: Chessboard, settings: RenderSettings, rng: np.random.Generator,
                target: tuple[float, float] | None = None, tries: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """A board pose in the left frame whose whole paper is inside both images.

    ``target`` (fractions of the image width and height) asks for the board centre near that spot:
    of the poses that fit, the one whose centre projects closest to it wins.
    """
    cam = rig.left
    centre = np.array([(board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0.0])
    outline = _paper_outline(board)
    paper_width = outline[1, 0] - outline[0, 0]
    distances = sorted(paper_width * cam.fx / (f * cam.width) for f in settings.apparent_width)
    best, best_dist = None, np.inf
    for _ in range(tries):
        rvec = np.array([rng.uniform(-1, 1) * settings.max_tilt, rng.uniform(-1, 1) * settings.max_tilt,
                         rng.uniform(-1, 1) * settings.max_roll])
        R = cv2.Rodrigues(rvec)[0]
        z = rng.uniform(*distances)
        fx, fy = (rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9)) if target is None else target
        aim = np.array([(fx * cam.width - cam.cx) / cam.fx * z, (fy * cam.height - cam.cy) / cam.fy * z, z])
        # Too close to the border for this tilt and distance: pull the aim towards the middle.
        for pull in (1.0, 0.8, 0.6, 0.4, 0.2, 0.0):
            t = np.array([aim[0] * pull, aim[1] * pull, z]) - R @ centre
            if _inside(outline, R, t, cam, settings.margin_px) and \
                    _inside(outline, rig.R @ R, rig.R @ t + rig.T, rig.right, settings.margin_px):
                break
        else:
            continue
        if target is None:
            return R, t
        k, d = _intrinsics(cam)
        px = cv2.projectPoints((R @ centre + t)[None], np.zeros(3), np.zeros(3), k, d)[0].ravel()
        dist = float(np.hypot(px[0] / cam.width - target[0], px[1] / cam.height - target[1]))
        if dist < best_dist:
            best, best_dist = (R, t), dist
    if best is None:
        raise RuntimeError("no board pose fits both images; use a smaller board or a wider distance range")
    return best


def _inside(points: np.ndarray, R: np.ndarray, t: np.ndarray, cam: CameraModel, margin: float) -> bool:
    cam_pts = points @ R.T + t
    if np.any(cam_pts[:, 2] <= 0.05):
        return False
    k, d = _intrinsics(cam)
    px = cv2.projectPoints(cam_pts, np.zeros(3), np.zeros(3), k, d)[0].reshape(-1, 2)
    return bool(np.all((px >= margin) & (px <= np.array([cam.width, cam.height]) - 1 - margin)))


def render_pairs(rig: StereoRig, board: Chessboard, count: int,
                 settings: RenderSettings = RenderSettings()) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` (left, right) grey image pairs of the board at varied poses, reproducible by seed."""
    rng = np.random.default_rng(settings.seed)
    rays_l, rays_r = ray_map(rig.left, settings.supersample), ray_map(rig.right, settings.supersample)
    bg_l = _background(rig.left, settings.supersample, rng)
    bg_r = _background(rig.right, settings.supersample, rng)
    # Aim the boards at a 3x3 grid of spots in turn, so the views cover the whole image.
    spots = [(x, y) for y in (0.1, 0.5, 0.9) for x in (0.1, 0.5, 0.9)]
    pairs = []
    for i in range(count):
        R, t = random_pose(rig, board, settings, rng, target=spots[i % len(spots)])
        left = render_view(rays_l, rig.left, board, R, t, bg_l, settings, rng)
        right = render_view(rays_r, rig.right, board, rig.R @ R, rig.R @ t + rig.T, bg_r, settings, rng)
        pairs.append((left, right))
    return pairs


def write_pairs(out_dir: Path | str, pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[Path, Path]:
    """Save as ``out_dir/left/pair_000.png`` and ``out_dir/right/pair_000.png``; returns both folders."""
    out_dir = Path(out_dir)
    folders = out_dir / "left", out_dir / "right"
    for folder in folders:
        folder.mkdir(parents=True, exist_ok=True)
    for i, (left, right) in enumerate(pairs):
        for folder, img in zip(folders, (left, right), strict=True):
            path = folder / f"pair_{i:03d}.png"
            if not cv2.imwrite(str(path), img):
                raise ConfigError(f"{path}: cannot write image")
    return folders
