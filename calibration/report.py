"""A one-page PNG of a stereo calibration: figures, every pair's detected corners, a rectified pair.

The contact sheet shows which shots were used (green) and which were rejected and why (red); the
rectified pair carries horizontal lines, along which the same scene point must appear in both images.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from calibration.stereo import Detection, StereoCalibration, rectify_images
from robot_hal import ConfigError
from robot_hal.camera_info import save_stereo_infos

THUMB_WIDTH = 200  # px per image on the contact sheet
COLUMNS = 3  # pairs per row
MAX_THUMBS = 60  # beyond this the sheet would be unreadable; the rest are counted
GAP = 6
GREEN, RED, WHITE, GREY = (60, 180, 60), (40, 40, 220), (255, 255, 255), (40, 40, 40)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _read(path: Path) -> np.ndarray | None:
    data = np.fromfile(str(path), dtype=np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def _text_block(lines: list[str], width: int, colour=WHITE, scale: float = 0.45) -> np.ndarray:
    height = 8 + 18 * len(lines)
    block = np.full((height, width, 3), GREY, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(block, line, (8, 20 + 18 * i), FONT, scale, colour, 1, cv2.LINE_AA)
    return block


def _thumb(img: np.ndarray | None, corners: np.ndarray | None, result: StereoCalibration,
           height: int) -> np.ndarray:
    if img is None:
        out = np.zeros((height, THUMB_WIDTH, 3), np.uint8)
        cv2.putText(out, "unreadable", (10, height // 2), FONT, 0.5, RED, 1, cv2.LINE_AA)
        return out
    if corners is not None:
        img = img.copy()
        cv2.drawChessboardCorners(img, result.board.pattern_size, corners, True)
    return cv2.resize(img, (THUMB_WIDTH, height), interpolation=cv2.INTER_AREA)


def contact_sheet(result: StereoCalibration) -> np.ndarray:
    """Every pair side by side with its corners drawn, labelled used or with the reason it was rejected."""
    w, h = result.image_size
    th = max(1, round(THUMB_WIDTH * h / w))
    reasons = {r.name: r.reason for r in result.rejected}
    used = set(result.used)
    tiles = []
    detections: tuple[Detection, ...] = result.detections[:MAX_THUMBS]
    for d in detections:
        left = _thumb(_read(d.pair.left), d.left, result, th)
        right = _thumb(_read(d.pair.right), d.right, result, th)
        ok = d.pair.name in used
        label = f"{d.pair.name}: used" if ok else f"{d.pair.name}: {reasons.get(d.pair.name, 'not used')}"
        caption = _text_block([label[:58]], 2 * THUMB_WIDTH + GAP, GREEN if ok else RED, 0.4)
        tile = np.vstack([np.hstack([left, np.full((th, GAP, 3), GREY, np.uint8), right]), caption])
        tiles.append(cv2.copyMakeBorder(tile, 3, 3, 3, 3, cv2.BORDER_CONSTANT, value=GREEN if ok else RED))
    tile_h, tile_w = tiles[0].shape[:2] if tiles else (th, 2 * THUMB_WIDTH)
    blank = np.full((tile_h, tile_w, 3), GREY, np.uint8)
    rows = []
    for start in range(0, len(tiles), COLUMNS):
        row = tiles[start:start + COLUMNS]
        row += [blank] * (COLUMNS - len(row))
        rows.append(np.hstack([np.hstack([t, np.full((tile_h, GAP, 3), GREY, np.uint8)]) for t in row]))
    sheet = np.vstack(rows) if rows else np.full((tile_h, COLUMNS * (tile_w + GAP), 3), GREY, np.uint8)
    hidden = len(result.detections) - len(detections)
    if hidden:
        sheet = np.vstack([sheet, _text_block([f"... {hidden} more pairs not shown"], sheet.shape[1])])
    return sheet


def rectified_pair(result: StereoCalibration, lines: int = 16) -> np.ndarray | None:
    """The first used pair, rectified, side by side, with horizontal epipolar lines across both."""
    by_name = {d.pair.name: d for d in result.detections}
    for name in result.used:
        d = by_name.get(name)
        left, right = (_read(d.pair.left), _read(d.pair.right)) if d else (None, None)
        if left is None or right is None:
            continue
        rl, rr = rectify_images(result, left, right)
        pair = np.hstack([rl, np.full((rl.shape[0], GAP, 3), GREY, np.uint8), rr])
        colours = [(0, 200, 255), (255, 160, 0), (0, 255, 120), (255, 0, 200)]
        for i in range(1, lines):
            y = round(i * pair.shape[0] / lines)
            cv2.line(pair, (0, y), (pair.shape[1] - 1, y), colours[i % len(colours)], 1, cv2.LINE_AA)
        caption = f"rectified {name}: a point must lie on the same line in both images " \
                  f"(mean row error {result.epipolar_error:.3f} px)"
        return np.vstack([_text_block([caption], pair.shape[1]), pair])
    return None


def write_report(path: Path | str, result: StereoCalibration) -> Path:
    path = Path(path)
    sheet = contact_sheet(result)
    width = sheet.shape[1]
    parts = [_text_block(["stereo calibration", *result.summary()], width)]
    if result.warnings:
        parts.append(_text_block([f"warning: {w}"[:150] for w in result.warnings], width, (80, 200, 255)))
    parts.append(sheet)
    rect = rectified_pair(result)
    if rect is not None:
        scale = width / rect.shape[1]
        size = (width, max(1, round(rect.shape[0] * scale)))
        parts.append(cv2.resize(rect, size, interpolation=cv2.INTER_AREA))
    page = np.vstack(parts)
    try:
        ok = cv2.imwrite(str(path), page)
    except cv2.error as e:
        raise ConfigError(f"{path}: cannot write the report ({e.err})") from None
    if not ok:
        raise ConfigError(f"{path}: cannot write the report")
    return path


def write_outputs(out_dir: Path | str, result: StereoCalibration, name: str = "stereo",
                  report: bool = True) -> list[Path]:
    """``left.yaml`` and ``right.yaml`` (camera_info with the rectified projections) and ``report.png``."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{out_dir}: cannot create the output folder ({e.strerror})") from None
    paths = list(save_stereo_infos(out_dir, *result.camera_infos(name)))
    if report:
        paths.append(write_report(out_dir / "report.png", result))
    return paths
