"""Stereo-camera calibration from chessboard image pairs.

Pipeline: pair the files of the two folders, find the board in both images (sub-pixel corners),
calibrate each camera alone (intrinsics and plumb_bob distortion), then the pair with the intrinsics
fixed (rotation and translation right <- left), then rectify. Pairs that cannot be used are kept
with the reason, so the user knows which shots to retake.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from calibration.board import Chessboard, find_corners, match_order
from robot_hal import ConfigError, HalError, StereoCameraModel
from robot_hal.camera_info import CameraInfo, stereo_model

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"}
MIN_PAIRS = 8
# Poor coverage: the union of the boards covers less than this fraction of an image.
MIN_COVERAGE = 0.5
# A pair is an outlier when its reprojection error exceeds both this and OUTLIER_FACTOR x the median.
OUTLIER_PX = 1.0
OUTLIER_FACTOR = 3.0
# Warn when a standard deviation exceeds this fraction of fx/fy, or of the width/height for cx/cy.
MAX_FOCAL_STD = 0.01
MAX_CENTRE_STD = 0.02
# Two pairs whose corners differ by less than this on average (px) show the same view.
DUPLICATE_PX = 2.0
# Refuse to write a result whose rectified rows disagree by more than this (px): it is broken.
UNUSABLE_EPIPOLAR_PX = 5.0
# Refuse cameras closer than this (m): the same images twice calibrate to a baseline of ~0.
MIN_BASELINE_M = 0.001


@dataclass(frozen=True)
class ImagePair:
    name: str
    left: Path
    right: Path


@dataclass(frozen=True)
class Rejected:
    name: str
    reason: str

    def __str__(self) -> str:
        return f"{self.name}: {self.reason}"


@dataclass(frozen=True)
class Detection:
    """Where the board was found in one pair; corners are N x 1 x 2 float32 pixels, None if not found."""

    pair: ImagePair
    left: np.ndarray | None
    right: np.ndarray | None


@dataclass(frozen=True)
class CameraCalibration:
    K: np.ndarray  # 3x3
    D: np.ndarray  # k1, k2, p1, p2, k3
    rms: float  # reprojection error over all used views (px)
    coverage: float  # fraction of the image covered by the union of the detected boards

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])


@dataclass(frozen=True)
class StereoCalibration:
    image_size: tuple[int, int]  # width, height (px)
    board: Chessboard
    left: CameraCalibration
    right: CameraCalibration
    R: np.ndarray  # rotation left -> right camera frame
    T: np.ndarray  # translation (m): X_right = R X_left + T
    rms: float  # stereo reprojection error of the pair (px)
    R1: np.ndarray  # rectification rotations and rectified projections (stereoRectify)
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    # Mean |row difference| of the same corner in the two rectified images (px): 0 if rectified well.
    epipolar_error: float
    used: tuple[str, ...]
    rejected: tuple[Rejected, ...]
    warnings: tuple[str, ...]
    detections: tuple[Detection, ...] = field(default=(), repr=False)

    @property
    def baseline(self) -> float:
        """Distance between the optical centres (m)."""
        return float(np.linalg.norm(self.T))

    @property
    def rectified_focal(self) -> float:
        return float(self.P1[0, 0])

    def camera_infos(self, name: str = "stereo") -> tuple[CameraInfo, CameraInfo]:
        w, h = self.image_size
        infos = [CameraInfo(w, h, f"{name}/{side}", _flat(cam.K), _flat(cam.D), _flat(rect), _flat(proj))
                 for side, cam, rect, proj in self.sides()]
        return infos[0], infos[1]

    def sides(self) -> tuple[tuple[str, CameraCalibration, np.ndarray, np.ndarray], ...]:
        """(name, camera, rectification rotation, rectified projection) for left and right."""
        return ("left", self.left, self.R1, self.P1), ("right", self.right, self.R2, self.P2)

    def stereo_model(self) -> StereoCameraModel:
        return stereo_model(*self.camera_infos())

    def summary(self) -> list[str]:
        w, h = self.image_size
        lines = [f"{len(self.used)} pairs used, {len(self.rejected)} rejected; images {w}x{h}"]
        for side, cam in (("left", self.left), ("right", self.right)):
            d = ", ".join(f"{v:+.4f}" for v in cam.D.ravel())
            lines.append(f"{side:<5} RMS {cam.rms:.3f} px  fx {cam.fx:.2f} fy {cam.fy:.2f} "
                         f"cx {cam.K[0, 2]:.2f} cy {cam.K[1, 2]:.2f} px  D [{d}]  "
                         f"coverage {cam.coverage:.0%}")
        lines.append(f"pair  RMS {self.rms:.3f} px  baseline {self.baseline * 1000:.2f} mm  rectified f "
                     f"{self.rectified_focal:.2f} px  epipolar error {self.epipolar_error:.3f} px")
        return lines


def _flat(a: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(a).ravel())


# ---- finding and pairing the images ----

def _images(folder: Path, side: str) -> list[Path]:
    if not folder.exists():
        raise ConfigError(f"{folder}: {side} image folder does not exist")
    if not folder.is_dir():
        raise ConfigError(f"{folder}: {side} image folder is not a directory")
    try:
        return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    except OSError as e:
        raise ConfigError(f"{folder}: cannot list the {side} image folder ({e.strerror})") from None


def _key(path: Path) -> str:
    """Pairing key: the last number in the name (left_0007.png <-> right_0007.png), else the name."""
    numbers = re.findall(r"\d+", path.stem)
    return str(int(numbers[-1])) if numbers else path.stem


def require_two_folders(left_dir: Path | str, right_dir: Path | str) -> None:
    """One folder given for both cameras (symlinks resolved) would calibrate to a baseline of 0."""
    if Path(left_dir).resolve() == Path(right_dir).resolve():
        raise ConfigError(f"{left_dir}, {right_dir}: the left and right images are the same folder; give each "
                          "camera's own")


def pair_images(left_dir: Path | str, right_dir: Path | str) -> tuple[list[ImagePair], list[Rejected]]:
    """Match the files of the two folders by name (or by the number in the name)."""
    require_two_folders(left_dir, right_dir)
    left_dir, right_dir = Path(left_dir), Path(right_dir)
    lefts, rights = _images(left_dir, "left"), _images(right_dir, "right")
    if not lefts:
        raise ConfigError(f"{left_dir}: no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in the left folder")
    if not rights:
        raise ConfigError(f"{right_dir}: no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in the right folder")
    same_names = {p.name for p in lefts} == {p.name for p in rights}
    key = (lambda p: p.name) if same_names else _key
    by_key_l, by_key_r = {key(p): p for p in lefts}, {key(p): p for p in rights}
    if len(by_key_l) != len(lefts) or len(by_key_r) != len(rights):
        # Names do not pair up unambiguously: fall back to sorted order.
        by_key_l = {str(i): p for i, p in enumerate(lefts)}
        by_key_r = {str(i): p for i, p in enumerate(rights)}
    pairs, rejected = [], []
    for k, lp in by_key_l.items():
        if k in by_key_r:
            pairs.append(ImagePair(lp.stem, lp, by_key_r[k]))
        else:
            rejected.append(Rejected(lp.name, f"no matching image in {right_dir}"))
    rejected += [Rejected(rp.name, f"no matching image in {left_dir}") for k, rp in by_key_r.items()
                 if k not in by_key_l]
    return pairs, rejected


def _read_gray(path: Path) -> np.ndarray | None:
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        return None
    return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None


def detect(pairs: list[ImagePair], board: Chessboard
           ) -> tuple[list[Detection], list[Rejected], tuple[int, int]]:
    """Find the board in every pair; returns all detections, the rejections, and the image size (w, h).

    One pass, one pair in memory at a time; pairs whose size differs from the most common one are
    rejected afterwards.
    """
    detections: list[Detection] = []
    notes: dict[str, str] = {}
    sizes: dict[str, tuple[int, int]] = {}
    for pair in pairs:
        left, right = _read_gray(pair.left), _read_gray(pair.right)
        if left is None or right is None:
            notes[pair.name] = f"cannot read the {'left' if left is None else 'right'} image"
        elif left.shape != right.shape:
            notes[pair.name] = f"image size mismatch: left {_wxh(left)}, right {_wxh(right)}"
        if pair.name in notes:
            detections.append(Detection(pair, None, None))
            continue
        sizes[pair.name] = (left.shape[1], left.shape[0])
        (cl, note_l), (cr, note_r) = find_corners(left, board), find_corners(right, board)
        if cl is not None and cr is not None:
            cr = match_order(cl, cr)
        detections.append(Detection(pair, cl, cr))
        if note_l or note_r:
            notes[pair.name] = f"{'left' if note_l else 'right'}: {note_l or note_r}"
        elif cl is None or cr is None:
            where = "either image" if cl is None and cr is None else ("left" if cl is None else "right")
            notes[pair.name] = f"board {board.cols}x{board.rows} not found in {where}"
    if not sizes:
        raise ConfigError(f"{pairs[0].left.parent}, {pairs[0].right.parent}: none of the {len(pairs)} "
                          "image pairs can be read")
    size = Counter(sizes.values()).most_common(1)[0][0]
    for name, wh in sizes.items():
        if wh != size and name not in notes:
            notes[name] = f"image size {wh[0]}x{wh[1]} differs from the others ({size[0]}x{size[1]})"
    # A pair of the wrong size keeps no corners, so nothing downstream can use it.
    kept = [Detection(d.pair, None, None) if sizes.get(d.pair.name, size) != size else d for d in detections]
    rejected = [Rejected(d.pair.name, notes[d.pair.name]) for d in kept if d.pair.name in notes]
    return kept, rejected, size


def _wxh(img: np.ndarray) -> str:
    return f"{img.shape[1]}x{img.shape[0]}"


# ---- coverage ----

_GRID_NAMES = (("top-left", "top", "top-right"), ("left", "centre", "right"),
               ("bottom-left", "bottom", "bottom-right"))


def coverage(corner_sets: list[np.ndarray], image_size: tuple[int, int]) -> tuple[float, list[str]]:
    """Fraction of the image inside the union of the boards' outlines, and the 3x3 cells with no corner."""
    w, h = image_size
    scale = min(1.0, 320 / max(w, h))  # a coarse mask is plenty for a percentage
    mask = np.zeros((max(1, round(h * scale)), max(1, round(w * scale))), np.uint8)
    counts = np.zeros((3, 3), int)
    for corners in corner_sets:
        pts = corners.reshape(-1, 2)
        hull = cv2.convexHull((pts * scale).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 1)
        cols = np.clip((pts[:, 0] * 3 / w).astype(int), 0, 2)
        rows = np.clip((pts[:, 1] * 3 / h).astype(int), 0, 2)
        np.add.at(counts, (rows, cols), 1)
    empty = [_GRID_NAMES[r][c] for r in range(3) for c in range(3) if counts[r, c] == 0]
    return float(mask.mean()), empty


# ---- calibration ----

class CalibrationError(HalError):
    """OpenCV could not solve for the cameras from the views given (e.g. all boards seen head-on)."""


def _calibrate_camera(obj: list[np.ndarray], img: list[np.ndarray], size: tuple[int, int], flags: int,
                      ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """RMS, K, D and the standard deviations of fx, fy, cx, cy (px)."""
    rms, k, d, _, _, std, _, _ = cv2.calibrateCameraExtended(obj, img, size, None, None, flags=flags)
    return float(rms), k, d.ravel()[:5], std.ravel()[:4]


def calibrate(detections: list[Detection], board: Chessboard, image_size: tuple[int, int],
              rejected: list[Rejected] | None = None, *, min_pairs: int = MIN_PAIRS, fix_k3: bool = True,
              alpha: float = 0.0, reject_outliers: bool = True, source: str = "") -> StereoCalibration:
    """Calibrate both cameras and the pair from detections; ``alpha`` is stereoRectify's free scaling."""
    rejected = list(rejected or [])
    usable = []
    for d in detections:
        if d.left is None or d.right is None:
            continue
        twin = next((u for u in usable if _same_view(u, d)), None)
        if twin is None:
            usable.append(d)
        else:  # a repeated view adds no constraint but would make the fit look more certain than it is
            rejected.append(Rejected(d.pair.name, f"same view as {twin.pair.name} (the board did not move)"))
    _require_pairs(usable, rejected, len(detections), min_pairs, source)
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-9)
    while True:
        obj = [board.object_points()] * len(usable)
        pts_l, pts_r = [d.left for d in usable], [d.right for d in usable]
        try:
            rms_l, k1, d1, std_l = _calibrate_camera(obj, pts_l, image_size, flags)
            rms_r, k2, d2, std_r = _calibrate_camera(obj, pts_r, image_size, flags)
            out = cv2.stereoCalibrateExtended(obj, pts_l, pts_r, k1, d1, k2, d2, image_size, None, None,
                                              flags=cv2.CALIB_FIX_INTRINSIC, criteria=criteria)
        except cv2.error as e:
            where = f"{source}: " if source else ""
            raise CalibrationError(f"{where}OpenCV could not calibrate from {len(usable)} pairs ({e.err}); "
                                   "tilt the board more between shots") from e
        rms, R, T, per_view = float(out[0]), out[5], out[6].ravel(), out[-1]
        view_err = per_view.reshape(len(usable), -1).max(axis=1)
        limit = max(OUTLIER_PX, OUTLIER_FACTOR * float(np.median(view_err)))
        outliers = [i for i, e in enumerate(view_err) if e > limit]
        if not reject_outliers or not outliers or len(usable) - len(outliers) < min_pairs:
            break
        for i in outliers:
            rejected.append(Rejected(usable[i].pair.name, f"reprojection error {view_err[i]:.2f} px (median "
                                     f"{np.median(view_err):.2f} px): board moved between shots?"))
        usable = [d for i, d in enumerate(usable) if i not in outliers]
        reject_outliers = False  # one pass: a second would chase noise
    _require_left_then_right(R, T, source)
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(k1, d1, k2, d2, image_size, R, T.reshape(3, 1),
                                                flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
    rows_l = [cv2.undistortPoints(p, k1, d1, R=R1, P=P1)[:, 0, 1] for p in pts_l]
    rows_r = [cv2.undistortPoints(p, k2, d2, R=R2, P=P2)[:, 0, 1] for p in pts_r]
    epipolar = float(np.mean(np.abs(np.concatenate(rows_l) - np.concatenate(rows_r))))
    if not np.isfinite(epipolar) or epipolar > UNUSABLE_EPIPOLAR_PX:
        where = f"{source}: " if source else ""
        raise CalibrationError(f"{where}the rectified rows disagree by {epipolar:.1f} px on average, so "
                               "the result is unusable; shoot more varied views (tilted, near and far, "
                               "in the corners)")

    warnings = []
    cams = []
    w, h = image_size
    for side, k, d, rms_cam, pts, std in (("left", k1, d1, rms_l, pts_l, std_l),
                                          ("right", k2, d2, rms_r, pts_r, std_r)):
        frac, empty = coverage(pts, image_size)
        cams.append(CameraCalibration(k, d, rms_cam, frac))
        focal_std, centre_std = max(std[0] / k[0, 0], std[1] / k[1, 1]), max(std[2] / w, std[3] / h)
        if focal_std > MAX_FOCAL_STD or centre_std > MAX_CENTRE_STD:
            warnings.append(f"{side} camera: intrinsics poorly constrained (fx +/- {std[0]:.1f} px, cx +/- "
                            f"{std[2]:.1f} px); tilt the board more and vary its distance")
        if frac < MIN_COVERAGE:
            warnings.append(f"{side} camera: the boards cover {frac:.0%} of the image "
                            f"(< {MIN_COVERAGE:.0%}); add views near the edges and corners")
        if empty:
            warnings.append(f"{side} camera: no board corners in the {', '.join(empty)} of the image")
    if epipolar > OUTLIER_PX:
        warnings.append(f"rectified rows disagree by {epipolar:.2f} px on average: pairs not synchronised?")
    if rms > OUTLIER_PX:
        warnings.append(f"pair RMS {rms:.2f} px is high: is the board flat, are the cameras synchronised?")
    warnings += [f"rejected {r}" for r in rejected]
    return StereoCalibration(image_size, board, cams[0], cams[1], R, T, rms, R1, R2, P1, P2, Q, epipolar,
                             tuple(d.pair.name for d in usable), tuple(rejected), tuple(warnings),
                             tuple(detections))


def _require_left_then_right(R: np.ndarray, T: np.ndarray, source: str) -> None:
    """The right camera's centre must lie apart from the left one, on its +x side (X_right = R X_left + T)."""
    where = f"{source}: " if source else ""
    baseline = float(np.linalg.norm(T))
    if baseline < MIN_BASELINE_M:
        raise ConfigError(f"{where}the cameras come out {baseline * 1000:.2f} mm apart: both folders hold the "
                          "same camera's images")
    right_x = float((-R.T @ T.reshape(3))[0])  # the right camera's centre, in the left camera's frame
    if right_x < 0:
        raise ConfigError(f"{where}the eyes look swapped: the right camera sits {-right_x * 1000:.1f} mm to the "
                          "left of the left one; give the left camera's images as --left, the right's as --right")


def _same_view(a: Detection, b: Detection, tolerance_px: float = DUPLICATE_PX) -> bool:
    return all(float(np.mean(np.linalg.norm((p - q).reshape(-1, 2), axis=1))) < tolerance_px
               for p, q in ((a.left, b.left), (a.right, b.right)))


def _require_pairs(usable: list[Detection], rejected: list[Rejected], total: int, min_pairs: int,
                   source: str) -> None:
    if len(usable) >= min_pairs:
        return
    # Group the reasons; sizes vary per pair, so they are counted as one kind.
    reasons = Counter(re.sub(r"\d+x\d+", "WxH", r.reason) if "size" in r.reason else r.reason
                      for r in rejected)
    why = "; ".join(f"{n} x {reason}" for reason, n in reasons.most_common())
    where = f"{source}: " if source else ""
    hint = " (--board counts inner corners: a board of 10x7 squares is 9x6)" if "not found" in why else ""
    raise ConfigError(f"{where}only {len(usable)} usable image pairs of {total} (need at least {min_pairs})"
                      + (f"; rejected: {why}" if why else "") + hint)


def calibrate_folders(left_dir: Path | str, right_dir: Path | str, board: Chessboard, **options
                      ) -> StereoCalibration:
    """Pair, detect and calibrate; too few usable pairs raises ConfigError saying why the rest failed."""
    pairs, unpaired = pair_images(left_dir, right_dir)
    if not pairs:
        raise ConfigError(f"{left_dir}, {right_dir}: no image names pair up between the two folders")
    detections, rejected, size = detect(pairs, board)
    source = f"{left_dir}, {right_dir}"
    return calibrate(detections, board, size, unpaired + rejected, source=source, **options)


def rectify_images(result: StereoCalibration, left: np.ndarray, right: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Both images remapped into the rectified pair: a scene point lands on the same row in both."""
    out = []
    for img, (_, cam, rect, proj) in zip((left, right), result.sides(), strict=True):
        m1, m2 = cv2.initUndistortRectifyMap(cam.K, cam.D, rect, proj, result.image_size, cv2.CV_16SC2)
        out.append(cv2.remap(img, m1, m2, cv2.INTER_LINEAR))
    return out[0], out[1]
