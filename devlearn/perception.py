"""Looking: detect the toy in both eyes, saccade to it, fixate, and read the visual space.

The retinal offset of a target is the cyclopean mean of both eyes' image offsets from the principal
point, as angles (``atan((u - cx) / fx)``, ``atan((v - cy) / fy)``). The saccade model maps an offset
to the eye-joint move that cancels it; it is learned in stage 2 from the robot's own eye babbling.
After fixation the visual-space coordinate is ``P = (pan, tilt, disparity)``: the eye joints plus the
move the saccade model says the residual offset still needs, and the disparity in focal lengths
(``(u_left - u_right) / fx`` = baseline / depth for the rectified pair).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_hal import StereoFrame

from .config import SaccadeConfig, VisionConfig
from .telemetry import Sink
from .vision import BallDetector, Detection


class SaccadeModel:
    """Retinal offset -> eye move, learned online by recursive least squares from eye babbling.

    An eye move shifts a target on the retina by a displacement that depends on where on the retina
    it started and on the head's tilt (the optics are not linear, and how far a pan turn shifts the
    image depends on the tilt), so the model is linear in features of the displacement ``d``, the
    starting offset ``o`` and the tilt ``t``. To centre a target at ``o``, ``d = o``.
    """

    n_features = 14

    def __init__(self, prior: float = 100.0):
        self.theta = np.zeros((self.n_features, 2))
        self.P = np.eye(self.n_features) * prior
        self.updates = 0

    @staticmethod
    def features(d: np.ndarray, o: np.ndarray, t: float) -> np.ndarray:
        dx, dy = d
        ox, oy = o
        return np.array([dx, dy, t * dx, t * dy, dx * dy, dx * dx, dy * dy, t * t * dx, t * t * dy, t * dx * dy,
                         ox * dx, oy * dy, ox * dy, oy * dx])

    def predict(self, offset: np.ndarray, tilt: float) -> np.ndarray:
        """The (pan, tilt) move that brings a target at ``offset`` to the centre."""
        return self.features(offset, offset, tilt) @ self.theta

    def learn(self, move: np.ndarray, offset_before: np.ndarray, offset_after: np.ndarray, tilt: float) -> None:
        """An eye move ``move`` shifted the target from ``offset_before`` to ``offset_after``."""
        x = self.features(offset_before - offset_after, offset_before, tilt)
        Px = self.P @ x
        gain = Px / (1.0 + x @ Px)
        self.theta += np.outer(gain, move - x @ self.theta)
        self.P -= np.outer(gain, Px)
        self.updates += 1

    def state_dict(self) -> dict:
        return {"theta": self.theta.tolist(), "P": self.P.tolist(), "updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.theta = np.asarray(state["theta"], dtype=float)
        self.P = np.asarray(state["P"], dtype=float)
        self.updates = int(state["updates"])


@dataclass(frozen=True)
class Look:
    """One stereo capture with what was found in each eye."""

    frame: StereoFrame
    left: Detection | None
    right: Detection | None
    offset: np.ndarray | None  # cyclopean retinal offset (rad), None when neither eye sees the toy
    disparity: float | None  # (u_left - u_right) / fx, None unless both eyes see it

    @property
    def both(self) -> bool:
        return self.left is not None and self.right is not None


@dataclass(frozen=True)
class Fixation:
    ok: bool
    P: np.ndarray | None  # raw visual space (pan rad, tilt rad, disparity in focal lengths)
    residual_px: float  # remaining offset at native resolution
    steps: int


class Eyes:
    """Detection, saccades and fixation through the (constrained) head."""

    def __init__(self, head, native_fx: float, vision: VisionConfig, saccade: SaccadeConfig, sink: Sink,
                 model: SaccadeModel):
        self.head = head
        self.native_fx = native_fx  # offsets are angles; tolerances are native pixels
        self.cfg = saccade
        self.detector = BallDetector(hsv_low=vision.hsv_low, hsv_high=vision.hsv_high)
        self.sink = sink
        self.model = model

    def look(self) -> Look:
        frame = self.head.capture()
        cam = self.head.camera_model
        left, right = self.detector.detect(frame.left), self.detector.detect(frame.right)
        self.sink.log_stereo(frame, [left, right])
        offsets = [np.arctan([(d.u - c.cx) / c.fx, (d.v - c.cy) / c.fy])
                   for d, c in ((left, cam.left), (right, cam.right)) if d is not None]
        offset = np.mean(offsets, axis=0) if offsets else None
        disparity = (left.u - right.u) / cam.left.fx if left is not None and right is not None else None
        return Look(frame, left, right, offset, disparity)

    def native_px(self, offset: np.ndarray) -> float:
        """Size of an angular offset in native-resolution pixels."""
        return float(np.linalg.norm(offset) * self.native_fx)

    def turn(self, pan: float, tilt: float) -> None:
        """Move the eyes and let them settle: a capture during the move would see a blur of poses."""
        self.head.move({"pan": pan, "tilt": tilt}, timeout=self.cfg.settle_timeout_s, tolerance=self.cfg.settle_rad)

    def saccade(self, look: Look) -> Look:
        """One predicted saccade toward the target of ``look``; returns the look after it."""
        tilt = look.frame.head["tilt"]
        move = self.model.predict(look.offset, tilt)
        self.turn(look.frame.head["pan"] + move[0], tilt + move[1])
        return self.look()

    def fixate(self, look: Look | None = None) -> Fixation:
        """Saccade until the target is centred in both eyes (within ``tolerance_px``), or give up."""
        look = look or self.look()
        for step in range(self.cfg.max_steps + 1):
            if look.offset is None:
                return Fixation(False, None, float("inf"), step)
            residual = self.native_px(look.offset)
            if look.both and residual <= self.cfg.tolerance_px:
                return Fixation(True, self.visual_position(look), residual, step)
            if step == self.cfg.max_steps:
                break
            look = self.saccade(look)
        return Fixation(False, None, residual, self.cfg.max_steps)

    def visual_position(self, look: Look) -> np.ndarray:
        """P = eye joints + the move the residual offset still needs, and the disparity."""
        pan, tilt = look.frame.head["pan"], look.frame.head["tilt"]
        correction = self.model.predict(look.offset, tilt)
        return np.array([pan + correction[0], tilt + correction[1], look.disparity])
