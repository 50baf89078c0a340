"""Looking: detect the toy in both eyes, saccade to it, fixate, and read the visual space.

The retinal offset of a target is the cyclopean mean of both eyes' image offsets from the principal
point, as angles (``atan((u - cx) / fx)``, ``atan((v - cy) / fy)``). The saccade model maps an offset
to the eye-joint move that cancels it; it is learned in stage 2 from the robot's own eye babbling.
After fixation the visual-space coordinate is ``P = (pan, tilt, disparity)``: the eye joints plus the
move the saccade model says the residual offset still needs, and the disparity in focal lengths
(``(u_left - u_right) / fx`` = baseline / depth for the rectified pair).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from devlearn.errors import LearningError
from devlearn.learning.rls import LinearRLS
from devlearn.perception.appearance import ToyAppearance
from devlearn.perception.tracking import ToyTrack, TrackStats
from devlearn.perception.vision import BallDetector, Detection
from devlearn.recording.telemetry import Sink
from devlearn.runs.profile import SaccadeConfig, TrackingConfig, VisionConfig
from robot_hal import StereoFrame


def retinal_offset(u: float, v: float, camera) -> np.ndarray:
    """The angles (rad) of pixel ``(u, v)`` from ``camera``'s principal point, right and down."""
    return np.arctan([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy])


class SaccadeModel(LinearRLS):
    """Retinal offset -> eye move, learned online by recursive least squares from eye babbling.

    An eye move shifts a target on the retina by a displacement that depends on where on the retina
    it started and on the head's tilt (the optics are not linear, and how far a pan turn shifts the
    image depends on the tilt), so the model is linear in features of the displacement ``d``, the
    starting offset ``o`` and the tilt ``t``. To centre a target at ``o``, ``d = o``.
    """

    n_features = 14

    @staticmethod
    def features(d: np.ndarray, o: np.ndarray, t: float) -> np.ndarray:
        dx, dy = d
        ox, oy = o
        return np.array([dx, dy, t * dx, t * dy, dx * dy, dx * dx, dy * dy, t * t * dx, t * t * dy, t * dx * dy,
                         ox * dx, oy * dy, ox * dy, oy * dx])

    def predict(self, offset: np.ndarray, tilt: float) -> np.ndarray:
        """The (pan, tilt) move that brings a target at ``offset`` to the centre."""
        return self.features(offset, offset, tilt) @ self.theta

    def displacement(self, move: np.ndarray, offset: np.ndarray, tilt: float) -> np.ndarray:
        """The inverse question: how far (``offset_before - offset_after``, rad) the eye move ``move``
        shifts a target seen at ``offset``. Newton's method on the model from ``d = offset`` (the
        displacement of the saccade the model would make there), with a numerical Jacobian."""
        d = np.asarray(offset, dtype=float).copy()
        h = 1e-4
        for _ in range(3):
            f = self.features(d, offset, tilt) @ self.theta - move
            J = np.column_stack([(self.features(d + e, offset, tilt) - self.features(d - e, offset, tilt)) @ self.theta
                                 / (2 * h) for e in np.eye(2) * h])
            if abs(np.linalg.det(J)) < 1e-12:  # an untrained model says nothing
                break
            d = d - np.linalg.solve(J, f)
        return d

    def learn(self, move: np.ndarray, offset_before: np.ndarray, offset_after: np.ndarray, tilt: float) -> None:
        """An eye move ``move`` shifted the target from ``offset_before`` to ``offset_after``."""
        self.update(self.features(offset_before - offset_after, offset_before, tilt), move)


@dataclass(frozen=True)
class Look:
    """One stereo capture with what was found in each eye."""

    frame: StereoFrame
    left: Detection | None
    right: Detection | None
    offset: np.ndarray | None  # cyclopean retinal offset (rad), None when neither eye sees the toy
    disparity: float | None  # (u_left - u_right) / fx, None unless both eyes see it
    eye_offsets: tuple[np.ndarray | None, np.ndarray | None]  # each eye's retinal offset (rad)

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

    def __init__(self, head, native_fx: float, vision: VisionConfig, saccade: SaccadeConfig,
                 tracking: TrackingConfig, sink: Sink, model: SaccadeModel):
        self.head = head
        self.native_fx = native_fx  # offsets are angles; tolerances are native pixels
        self.cfg = saccade
        self.tracking = tracking
        self.vision = vision
        self.detector = BallDetector(hsv_low=vision.hsv_low, hsv_high=vision.hsv_high)
        self._watched: BallDetector | None = None  # another target than the toy (see watching)
        # The learned toy colour (vision.appearance = "learned"): None until a toy was put in the hand.
        self.appearance: ToyAppearance | None = None
        self.last_look: Look | None = None
        self.sink = sink
        self.model = model
        # One look's offset std (rad): the floor until stage 1 measures the jitter at native resolution.
        self.measurement_rad = tracking.measurement_floor_px / native_fx
        self.stats = TrackStats()

    @property
    def knows_toy(self) -> bool:
        return self.vision.appearance == "window" or self.appearance is not None

    def set_appearance(self, appearance: ToyAppearance) -> None:
        self.appearance = self.detector.colour = appearance

    def learn_appearance(self, before: StereoFrame, after: StereoFrame) -> ToyAppearance:
        """The toy's colour from captures just before and after it was put in the hand (raises
        AppearanceError when it could not be told from the scene)."""
        h, w = after.left.shape[:2]
        appearance = ToyAppearance.learn([before.left, before.right], [after.left, after.right],
                                         min_pixels=int(2 * self.detector.min_area_for(w, h)))
        self.set_appearance(appearance)
        return appearance

    @contextmanager
    def watching(self, detector: BallDetector) -> Iterator[None]:
        """Look at and fixate another target (the hand marker) with the same saccades and filter, so
        its visual position is measured as the toy's is; the toy's colour is not adapted meanwhile."""
        self._watched = detector
        try:
            yield
        finally:
            self._watched = None

    def look(self) -> Look:
        if self._watched is None and not self.knows_toy:
            raise LearningError("eyes: no toy colour learned yet (a toy must be put in the hand first)")
        self.stats.looks += 1
        frame = self.head.capture()
        cam = self.head.camera_model
        detector = self._watched or self.detector
        left, right = detector.detect(frame.left), detector.detect(frame.right)
        self.sink.log_stereo(frame, [left, right])
        eyes = tuple(None if d is None else retinal_offset(d.u, d.v, c)
                     for d, c in ((left, cam.left), (right, cam.right)))
        seen = [o for o in eyes if o is not None]
        offset = np.mean(seen, axis=0) if seen else None
        disparity = (left.u - right.u) / cam.left.fx if left is not None and right is not None else None
        self.last_look = Look(frame, left, right, offset, disparity, eyes)
        return self.last_look

    def _adapt(self) -> None:
        """A fixated toy is the toy: its pixels pull the learned colour toward how it looks now."""
        look, rate = self.last_look, self.vision.adapt_rate
        if self.appearance is None or self._watched is not None or rate <= 0 or not look.both:
            return
        for image, d in ((look.frame.left, look.left), (look.frame.right, look.right)):
            self.appearance.adapt(image, d.u, d.v, d.radius, rate)
        self.sink.log_scalar("perception/toy_hue_deg", 2 * self.appearance.hue)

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
        self.stats.fixations += 1
        fix = self._fixate_tracked(look) if self.tracking.enabled else self._fixate_untracked(look)
        self.stats.failed += not fix.ok
        if fix.ok:
            self._adapt()
        return fix

    def _fixate_untracked(self, look: Look) -> Fixation:
        """Each look stands alone: saccade from what it shows."""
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

    def _fixate_tracked(self, look: Look) -> Fixation:
        """Fixation through the filter (devlearn.perception.tracking): each saccade aims at the estimate, moves it
        by the shift the saccade model expects of the move made, and the look after it corrects it.
        A look that disagrees with the prediction is looked at again before it is believed (twice:
        the toy really moved, and the track starts anew from it); a look without the toy coasts on
        the prediction, up to ``max_coast`` in a row."""
        cfg, stats = self.tracking, self.stats
        floor = cfg.measurement_floor_px / self.native_fx
        track = ToyTrack(max(self.measurement_rad, floor), cfg.shift_error, cfg.shift_floor_px / self.native_fx,
                         cfg.gate_sigma)
        accepted, coasting, coasted = track.start(list(look.eye_offsets)), 0, False
        if not accepted:
            return Fixation(False, None, float("inf"), 0)
        for step in range(self.cfg.max_steps + 1):
            residual = self.native_px(track.offset)
            if accepted == 2 and residual <= self.cfg.tolerance_px:
                stats.recovered += coasted
                return Fixation(True, self._tracked_position(look.frame.head, track), residual, step)
            if step == self.cfg.max_steps:
                break
            before, aim = look.frame.head, track.offset
            move = self.model.predict(aim, before["tilt"])
            self.turn(before["pan"] + move[0], before["tilt"] + move[1])
            look = self.look()
            made = np.array([look.frame.head["pan"] - before["pan"], look.frame.head["tilt"] - before["tilt"]])
            track.predict(-self.model.displacement(made, aim, before["tilt"]))
            accepted, rejected = self._correct(track, look)
            if rejected and not accepted:
                look = self.look()
                accepted, rejected = self._correct(track, look)
                if rejected and not accepted:
                    accepted = track.start(list(look.eye_offsets))
            if look.offset is None:
                coasting += 1
                coasted = True
                stats.coasted += 1
                if coasting > cfg.max_coast:
                    stats.lost += 1
                    return Fixation(False, None, float("inf"), step + 1)
            else:
                coasting = 0
        return Fixation(False, None, residual, self.cfg.max_steps)

    def _correct(self, track: ToyTrack, look: Look) -> tuple[int, int]:
        accepted, rejected = track.update(list(look.eye_offsets))
        self.stats.rejected += rejected
        self.sink.log_track(look.frame, self._track_pixels(track), track.std_rad * self.head.camera_model.left.fx)
        return accepted, rejected

    def _track_pixels(self, track: ToyTrack) -> list[tuple[float, float]]:
        """Each eye's estimated (u, v) in the current images: ``u = cx + fx tan(offset)``, the
        inverse of how :meth:`look` turns a detection into an offset."""
        cam = self.head.camera_model
        return [(c.cx + c.fx * np.tan(o[0]), c.cy + c.fy * np.tan(o[1]))
                for o, c in zip(track.offsets(), (cam.left, cam.right), strict=True)]

    def visual_position(self, look: Look) -> np.ndarray:
        """P = eye joints + the move the residual offset still needs, and the disparity."""
        pan, tilt = look.frame.head["pan"], look.frame.head["tilt"]
        correction = self.model.predict(look.offset, tilt)
        return np.array([pan + correction[0], tilt + correction[1], look.disparity])

    def _tracked_position(self, head: dict[str, float], track: ToyTrack) -> np.ndarray:
        """P from the filter's estimate: its residual offset and the disparity of its two eyes'
        estimates, ``(u_left - u_right) / fx``."""
        (u_l, _), (u_r, _) = self._track_pixels(track)
        correction = self.model.predict(track.offset, head["tilt"])
        return np.array([head["pan"] + correction[0], head["tilt"] + correction[1],
                         (u_l - u_r) / self.head.camera_model.left.fx])
