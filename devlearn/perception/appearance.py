"""The toy's colour, learned by the robot from the pixels that appeared when a toy was put in its
hand, and adapted as it plays; the hand marker's, from the pixels that moved when the arm moved.
No toy colour is configured: a window in the profile is only used with ``vision.appearance =
"window"``; the marker's configured colour only says which moving colour is the marker.

The model is a hue band with saturation and value floors (OpenCV HSV: hue 0-179, circular). Hue
and saturation barely change with the scene's brightness (a 0.6-1.5x scale of every channel keeps
them unless a channel clips), so the value floor is set well below what was seen.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

HUE_PERIOD = 180  # OpenCV's hue circle
HUE_BIN = 4  # histogram bins of 4 hue units (8 degrees)
# A pixel changed when its three channels moved by more than this in sum (8-bit levels): well above
# sensor noise (a few levels per channel), well below a toy against the floor.
CHANGE_LEVELS = 45
# Pixels below these are greyish or dark (the blue-grey floor has saturation 76): their hue says little.
MIN_SATURATION = 90
MIN_VALUE = 40
# A changed pixel is the toy's when its hue was not in view within this many pixels (at 160 px
# wide) before the toy came: the fingers closing change pixels too, but to a colour seen beside them.
NEIGHBOURHOOD_PX = 4
# The toy's pixels: within this many hue units of the most novel hue; the band is never narrower
# than HUE_FLOOR (sensor noise and white balance) nor wider than HUE_CEILING around its centre.
MODE_HALF_WIDTH = 15
HUE_FLOOR = 3.0
HUE_CEILING = 12.0
BAND_SIGMAS = 3.0
# A configured marker colour seeds the learned one: the moving pixels within this many hue units of it.
SEED_REACH = 15


class AppearanceError(ValueError):
    """The toy in the hand could not be told from the scene; the message says what to change."""


def _hue_distance(h: np.ndarray, centre: float) -> np.ndarray:
    d = np.abs(np.asarray(h, dtype=float) - centre) % HUE_PERIOD
    return np.minimum(d, HUE_PERIOD - d)


def _circular_stats(h: np.ndarray) -> tuple[float, float]:
    """Mean and spread of hues (OpenCV units) on the hue circle."""
    a = np.asarray(h, dtype=float) * (2 * np.pi / HUE_PERIOD)
    c, s = np.cos(a).mean(), np.sin(a).mean()
    mean = (np.arctan2(s, c) % (2 * np.pi)) * HUE_PERIOD / (2 * np.pi)
    r = min(1.0, float(np.hypot(c, s)))
    std = np.sqrt(-2 * np.log(max(r, 1e-12))) * HUE_PERIOD / (2 * np.pi)
    return float(mean), float(std)


def _moved_pixels(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """HSV of the saturated pixels that changed, in both images: where a moving part was, and
    where it is now."""
    changed = np.abs(after.astype(int) - before.astype(int)).sum(axis=2) > CHANGE_LEVELS
    out = []
    for image in (before, after):
        hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        out.append(hsv[changed & (hsv[..., 1] >= MIN_SATURATION) & (hsv[..., 2] >= MIN_VALUE)])
    return np.concatenate(out)


def _new_colour_pixels(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """HSV of the pixels that changed to a colour not in view near them before: the toy, and not the
    fingers that closed on it (their colour was a few pixels away) nor the rest of the robot."""
    hb, ha = cv2.cvtColor(before, cv2.COLOR_RGB2HSV), cv2.cvtColor(after, cv2.COLOR_RGB2HSV)
    changed = np.abs(after.astype(int) - before.astype(int)).sum(axis=2) > CHANGE_LEVELS
    coloured = lambda hsv: (hsv[..., 1] >= MIN_SATURATION) & (hsv[..., 2] >= MIN_VALUE)  # noqa: E731
    candidates = changed & coloured(ha)
    n_bins = HUE_PERIOD // HUE_BIN
    bins_before = np.where(coloured(hb), hb[..., 0].astype(int) // HUE_BIN, -9)
    bins_after = ha[..., 0].astype(int) // HUE_BIN
    r = max(1, round(NEIGHBOURHOOD_PX * after.shape[1] / 160))
    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
    for b in np.unique(bins_after[candidates]):
        near = np.isin(bins_before, [(b - 1) % n_bins, b, (b + 1) % n_bins]).astype(np.uint8)
        if near.any():
            seen_near = cv2.dilate(near, kernel) > 0
            candidates &= ~((bins_after == b) & seen_near)
    return ha[candidates]


@dataclass
class ToyAppearance:
    hue: float  # centre of the band (OpenCV units)
    hue_spread: float  # std of the toy's hue
    min_saturation: float
    min_value: float
    adapted: int = 0  # looks the model has adapted to since it was learned

    @property
    def half_width(self) -> float:
        return min(HUE_CEILING, max(HUE_FLOOR, self.hue_spread)) * BAND_SIGMAS

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """uint8 0/255 mask of the pixels of ``hsv`` (OpenCV HSV image) that look like the toy: the
        band as one or two (where it wraps) OpenCV ranges, 20x faster than the same test in numpy."""
        lo, hi = math.ceil(self.hue - self.half_width), math.floor(self.hue + self.half_width)
        s, v = math.ceil(self.min_saturation), math.ceil(self.min_value)
        ranges = [(lo, hi)] if 0 <= lo and hi < HUE_PERIOD else \
            [(0, hi % HUE_PERIOD), (lo % HUE_PERIOD, HUE_PERIOD - 1)]
        out = None
        for a, b in ranges:
            m = cv2.inRange(hsv, np.array([a, s, v], np.uint8), np.array([b, 255, 255], np.uint8))
            out = m if out is None else cv2.bitwise_or(out, m)
        return out

    @classmethod
    def learn(cls, before: list[np.ndarray], after: list[np.ndarray], min_pixels: int) -> ToyAppearance:
        """From RGB images taken just before and just after a toy was put in the hand (same head
        pose, one pair per eye): the colour that appeared. Raises AppearanceError when fewer than
        ``min_pixels`` new coloured pixels were found."""
        toy = np.concatenate([_new_colour_pixels(b, a) for b, a in zip(before, after, strict=True)])
        if len(toy) < min_pixels:
            raise AppearanceError(f"{len(toy)} pixels of a new colour appeared where the toy was put "
                                  f"(need {min_pixels})")
        return cls.fit(toy)

    @classmethod
    def learn_moving(cls, before: list[np.ndarray], after: list[np.ndarray], seed_hue: float,
                     min_pixels: int) -> ToyAppearance:
        """From RGB images taken before and after the arm moved (same head pose, one pair per eye):
        the colour of what moved that lies nearest ``seed_hue`` (OpenCV units), the hand marker's.
        Every saturated part of the arm moves too; the seed says which of them is the marker."""
        moved = np.concatenate([_moved_pixels(b, a) for b, a in zip(before, after, strict=True)])
        near = moved[_hue_distance(moved[:, 0], seed_hue) <= SEED_REACH] if len(moved) else moved
        if len(near) < min_pixels:
            raise AppearanceError(f"{len(near)} pixels near hue {2 * seed_hue:.0f} deg moved with the arm "
                                  f"(need {min_pixels})")
        return cls.fit(near)

    @classmethod
    def fit(cls, pixels: np.ndarray) -> ToyAppearance:
        """The band of one colour from HSV ``pixels`` that are mostly of it."""
        # Pixels the toy covers only in part blend its colour with what is behind it (at low acuity
        # the red fingers can pull the hue by 40 degrees); they are less saturated: the most saturated
        # half of the new pixels says what the toy's hue is.
        pure = pixels[pixels[:, 1] >= np.median(pixels[:, 1])]
        counts = np.bincount(pure[:, 0].astype(int) // HUE_BIN, minlength=HUE_PERIOD // HUE_BIN).astype(float)
        mode = (float(np.argmax(counts + np.roll(counts, 1) + np.roll(counts, -1))) + 0.5) * HUE_BIN
        hue, spread = _circular_stats(pure[_hue_distance(pure[:, 0], mode) <= MODE_HALF_WIDTH, 0])
        pixels = pixels[_hue_distance(pixels[:, 0], hue) <= MODE_HALF_WIDTH]
        # Edge pixels blend the toy with what is behind it: floors well below the typical pixel.
        s_min = max(MIN_SATURATION, 0.6 * float(np.percentile(pixels[:, 1], 25)))
        v_min = max(MIN_VALUE * 0.75, 0.4 * float(np.percentile(pixels[:, 2], 25)))
        return cls(hue, spread, s_min, v_min)

    def adapt(self, image_rgb: np.ndarray, u: float, v: float, radius: float, rate: float) -> None:
        """Follow the toy's colour: the band's pixels inside the toy's disc (centre ``u, v``,
        ``radius`` px) pull the band's centre and spread by ``rate``."""
        r = max(1.0, 0.7 * radius)
        x0, y0 = max(0, int(u - r)), max(0, int(v - r))
        hsv = cv2.cvtColor(np.ascontiguousarray(image_rgb[y0:int(v + r) + 2, x0:int(u + r) + 2]), cv2.COLOR_RGB2HSV)
        yy, xx = np.ogrid[:hsv.shape[0], :hsv.shape[1]]
        disc = (xx + x0 - u) ** 2 + (yy + y0 - v) ** 2 <= r ** 2
        px = hsv[disc & (self.mask(hsv) > 0)]
        if len(px) < 2:
            return
        hue, spread = _circular_stats(px[:, 0])
        d = (hue - self.hue + HUE_PERIOD / 2) % HUE_PERIOD - HUE_PERIOD / 2
        self.hue = float((self.hue + rate * d) % HUE_PERIOD)
        self.hue_spread = float((1 - rate) * self.hue_spread + rate * spread)
        self.adapted += 1

    def state_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_state_dict(cls, state: dict) -> ToyAppearance:
        return cls(**{k: float(v) if k != "adapted" else int(v) for k, v in state.items()})
