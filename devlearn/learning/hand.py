"""The robot watches its own hand: the loop closed on the hand marker, the paper's future work ("a
close-loop method may be used to improve the success rate of grasping").

The robot learns what its marker looks like from what moves when its arm moves, and where the
marker appears when the hand is right for a toy, by revisiting the near-body stage's own put-down
poses without a toy. A grasp then starts from R1's open-loop answer and corrects the arm until the
marker appears there, by a model learned from the same looks of where the marker appears for the
joints. The curriculum's learning stays the paper's: only the skills that use the learned maps call
this module (docs/learner.md, "Closing the loop").
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from devlearn.errors import LearningError
from devlearn.learning.learner import Learner
from devlearn.learning.skills import GraspAttempt, above, close_and_lift, hand_above, park_arm
from devlearn.perception.appearance import (
    HUE_FLOOR,
    HUE_PERIOD,
    MIN_SATURATION,
    MIN_VALUE,
    AppearanceError,
    ToyAppearance,
)
from devlearn.perception.vision import BallDetector
from devlearn.runs.profile import ClosedLoopConfig
from robot_hal import HandMarker

# How far the shoulder turns from home while the eyes watch what moves (rad).
SHOULDER_SWING = 0.3
# Fewest revisited poses at which the marker must be seen for the offsets to be fitted.
MIN_POSES = 12  # more than the 10 coefficients of the quadratic forward model
GOAL_NEIGHBOURS = 15  # revisited toys each goal is fitted to
# Tikhonov damping of a correction, relative to the weighted Jacobian's mean squared gain.
DAMPING = 0.01
MIN_STEP = 0.002  # rad: a smaller correction is not worth a move
POSES = ("above", "grasp")  # the hand above the toy (elbow raised), and where it closes
MOVED = ("shoulder", "elbow", "wrist")  # the joints a correction moves (the gripper stays open)


@dataclass
class HandModel:
    """What the robot knows of its hand: the marker's colour, and what it saw at the revisited
    near-body poses: where each toy lay (``toys``, normalised visual space), the joints that put it
    there, and where the marker appeared with the hand at them, above and at the grasp."""

    appearance: ToyAppearance
    toys: np.ndarray  # (N, 3)
    joints: np.ndarray  # (N, 3): shoulder, elbow, wrist
    markers: dict[str, np.ndarray]  # pose -> (N, 3)
    r1_rms: np.ndarray  # (3,): R1's joint error (rad) at the revisited poses
    settings: ClosedLoopConfig = ClosedLoopConfig()

    def __post_init__(self) -> None:
        # Where the marker appears for the joints: its slopes are the Jacobian a correction inverts
        # (R1's own is nearly flat where its kernels are wide: it moved the arm by nothing).
        self.forward = {pose: np.linalg.lstsq(quadratic(self.joints), m, rcond=None)[0]
                        for pose, m in self.markers.items()}
        self.goal_rms = {pose: self._goal_rms(pose) for pose in self.markers}

    @property
    def detector(self) -> BallDetector:
        return BallDetector(colour=self.appearance)

    def goal(self, P: np.ndarray, pose: str, exclude: int | None = None) -> np.ndarray:
        """Where the marker should appear for the toy at ``P``: an affine fit of the marker's offset
        from the toy over the ``GOAL_NEIGHBOURS`` revisited toys nearest ``P`` (leave-one-out on 77
        poses: 0.023 rms in disparity, against 0.036 for one affine and 0.028 for one quadratic fit
        over all). ``exclude`` leaves one revisited pose out, to measure the fit."""
        keep = np.arange(len(self.toys)) != exclude
        toys, offsets = self.toys[keep], (self.markers[pose] - self.toys)[keep]
        near = np.argsort(np.linalg.norm(toys - P, axis=1))[:GOAL_NEIGHBOURS]
        A = np.column_stack([toys[near], np.ones(len(near))])
        return P + np.append(P, 1.0) @ np.linalg.lstsq(A, offsets[near], rcond=None)[0]

    def jacobian(self, q: dict[str, float], pose: str) -> np.ndarray:
        """d marker / d (shoulder, elbow, wrist) at the joints ``q``, from the forward model."""
        x = np.array([q[name] for name in MOVED])
        h = 1e-3
        cols = [(quadratic((x + e)[None]) - quadratic((x - e)[None]))[0] @ self.forward[pose] / (2 * h)
                for e in np.eye(3) * h]
        return np.column_stack(cols)

    def _goal_rms(self, pose: str) -> np.ndarray:
        """Leave-one-out error of :meth:`goal` per visual axis (pan, tilt, disparity): how well the
        marker's place at a right grasp is known, its measurement's scatter included."""
        errors = [self.goal(P, pose, exclude=i) - self.markers[pose][i] for i, P in enumerate(self.toys)]
        return np.sqrt(np.mean(np.square(errors), axis=0))

    def summary(self) -> dict:
        return {"marker_hue_deg": round(2 * self.appearance.hue, 1), "poses": len(self.toys),
                "goal_rms": {pose: self.goal_rms[pose].round(4).tolist() for pose in POSES},
                "r1_rms_rad": self.r1_rms.round(4).tolist()}


def quadratic(X: np.ndarray) -> np.ndarray:
    """Quadratic features of (N, 3) rows: where the marker appears bends with the joints (an affine
    model of it sent two of 12 corrected grasps 40 mm away)."""
    X = np.asarray(X, dtype=float)
    i, j = np.triu_indices(3)
    return np.column_stack([X, X[:, i] * X[:, j], np.ones(len(X))])


def configured_colour(marker: HandMarker) -> ToyAppearance:
    """The marker's configured colour as the narrowest band a learned one gets (+-18 deg: the arm's
    blue is 44 deg away): what ``devlearn check`` looks for before anything is learned."""
    return ToyAppearance(colorsys.rgb_to_hsv(*marker.color)[0] * HUE_PERIOD, HUE_FLOOR, MIN_SATURATION, MIN_VALUE)


def learn_marker_appearance(learner: Learner) -> ToyAppearance:
    """The hand at home is in view of the eyes at home: turn the shoulder and learn the colour that
    moved nearest the configured one. Raises LearningError when the marker was not seen moving or is
    not seen by both eyes afterwards."""
    body = learner.body
    marker = body.marker
    if marker is None:
        raise LearningError("closed loop: the robot has no hand marker (robot.marker in its config)")
    seed_hue = configured_colour(marker).hue
    body.go_home()
    acuity = body.resolution
    body.set_resolution(None)  # the marker is a few pixels: seen at native resolution, as the toy is
    try:
        wait = learner.cfg.timing.arm_move_s
        home = body.arm.read()["shoulder"]
        before = body.head.capture()
        body.arm.move({"shoulder": home + SHOULDER_SWING}, timeout=wait)
        after = body.head.capture()
        h, w = after.left.shape[:2]
        min_pixels = int(2 * learner.eyes.detector.min_area_for(w, h))
        try:
            appearance = ToyAppearance.learn_moving([before.left, before.right], [after.left, after.right],
                                                    seed_hue, min_pixels)
        except AppearanceError as e:
            raise LearningError(f"closed loop: the hand marker was not seen moving with the arm ({e}): check "
                                f"that it is fixed where robot.marker says and lit, in view at the home pose") from None
        seen = [BallDetector(colour=appearance).detect(image) for image in (after.left, after.right)]
        body.arm.move({"shoulder": home}, timeout=wait)
    finally:
        body.set_resolution(acuity)
    if None in seen:
        raise LearningError("closed loop: the hand marker is seen by one eye only at the home pose")
    learner.sink.log_event(f"hand marker colour learned: hue {2 * appearance.hue:.0f} deg "
                           f"(+-{2 * appearance.half_width:.0f}), saturation >= {appearance.min_saturation:.0f}")
    return appearance


def look_at_marker(learner: Learner, detector: BallDetector) -> np.ndarray | None:
    """Fixate the marker, as the toy is fixated: its normalised visual position, or None."""
    with learner.eyes.watching(detector):
        fix = learner.eyes.fixate()
    return learner.visual.normalise(fix.P) if fix.ok else None


def turn_eyes_to(learner: Learner, P: np.ndarray) -> None:
    """Point the eyes where the (normalised) visual position ``P`` was seen."""
    pan, tilt, _ = learner.visual.denormalise(P)
    learner.eyes.turn(float(pan), float(tilt))


def learn_hand(learner: Learner, settings: ClosedLoopConfig) -> HandModel:
    """The marker's colour, then its offsets from a toy at a right grasp, from ``calibration_poses``
    near-body samples spread over the pool: at each, the eyes turn to where the toy lay, the open hand
    goes above and down to the joints that put the toy there, and the eyes fixate the marker."""
    appearance = learn_marker_appearance(learner)
    detector = BallDetector(colour=appearance)
    pool = learner.pools["near_body"]
    if len(pool) < MIN_POSES:
        raise LearningError(f"closed loop: the near-body pool has {len(pool)} samples (need {MIN_POSES})")
    X, Y = np.array(pool.inputs), np.array(pool.outputs)
    n = min(settings.calibration_poses, len(X))
    wait = learner.cfg.timing.arm_move_s
    learner.body.playground.remove_toys()
    toys, joints, seen = [], [], {pose: [] for pose in POSES}
    for i in np.linspace(0, len(X) - 1, n).round().astype(int):
        P, q = X[i], learner.joints.denormalise(Y[i])
        turn_eyes_to(learner, P)
        q = hand_above(learner, q)
        m_above = look_at_marker(learner, detector)
        learner.body.arm.move(q, timeout=wait)
        m_grasp = look_at_marker(learner, detector)
        learner.body.arm.move(above(learner, q), timeout=wait)
        if m_above is not None and m_grasp is not None:
            toys.append(P)
            joints.append([q[name] for name in MOVED])
            seen["above"].append(m_above)
            seen["grasp"].append(m_grasp)
    park_arm(learner)
    if len(toys) < MIN_POSES:
        raise LearningError(f"closed loop: the hand marker was seen at {len(toys)} of {n} near-body poses "
                            f"(need {MIN_POSES}); see docs/hardware.md, 'The hand marker'")
    toys, joints = np.array(toys), np.array(joints)
    answers = np.array([[q[name] for name in MOVED] for q in map(learner.joints.denormalise, learner.r1.predict(toys))])
    r1_rms = np.sqrt(np.mean((answers - joints) ** 2, axis=0))
    hand = HandModel(appearance, toys, joints, {k: np.array(v) for k, v in seen.items()}, r1_rms, settings)
    rms = hand.summary()["goal_rms"]
    learner.sink.log_event(f"hand learned from {len(toys)} of {n} near-body poses; the marker's goal is "
                           f"known to {rms['grasp']} (pan, tilt, disparity rms) at the grasp")
    return hand


def r1_jacobian(learner: Learner, P: np.ndarray, h: float = 0.01) -> np.ndarray:
    """dq/dP of R1 at ``P`` (rad per normalised visual unit), one row per arm joint, by central
    differences on the network's own output (not clipped to the joint ranges, so it does not vanish
    at an edge)."""
    spans = np.array([s.span for s in learner.joints.specs])
    cols = [(learner.r1.predict((P + e)[None])[0] - learner.r1.predict((P - e)[None])[0]) / (2 * h)
            for e in np.eye(3) * h]
    return np.column_stack(cols) * spans[:, None]


def correct_arm(learner: Learner, hand: HandModel, P: np.ndarray, start: dict[str, float], q: dict[str, float],
                pose: str, limit: int) -> tuple[dict[str, float], int]:
    """At ``pose``, up to ``limit`` corrections of the joints ``q``: look at the marker, and unless
    it is within ``gate`` standard errors of its goal (the goal's leave-one-out error and the look's
    own, taken as equal), move the arm by the damped least-squares step, each axis weighted by its
    standard error, that the marker's learned Jacobian says brings it there. So a good R1's grasp is
    left alone and a poor one's is corrected, and the disparity, which the eyes measure poorly at
    the hand, counts for what it shows. No joint goes further from R1's answer ``start`` than
    ``trust`` times R1's error at the revisited poses. Returns the corrected joints and how many
    corrections were made; a marker not seen ends the corrections."""
    cfg = hand.settings
    goal, detector = hand.goal(P, pose), hand.detector
    weight = 1.0 / (np.sqrt(2.0) * hand.goal_rms[pose])
    bound = cfg.trust * hand.r1_rms
    arm, wait = learner.body.arm, learner.cfg.timing.arm_move_s
    made = 0
    for k in range(limit):
        m = look_at_marker(learner, detector)
        if m is None:
            learner.sink.log_event(f"closed loop, {pose}: the marker is not in view; the grasp goes on as it is",
                                   "WARN")
            break
        z = (goal - m) * weight
        learner.sink.log_scalar(f"closed_loop/{pose}_error", float(np.linalg.norm(z)))
        if np.linalg.norm(z) <= cfg.gate:
            break
        J = hand.jacobian(q, pose) * weight[:, None]
        step = np.linalg.solve(J.T @ J + DAMPING * np.trace(J.T @ J) / 3 * np.eye(3), J.T @ z)
        step = np.clip(step, -cfg.max_correction, cfg.max_correction)
        now = np.array([q[name] - start[name] for name in MOVED])
        step = np.clip(now + step, -bound, bound) - now
        if np.abs(step).max() < MIN_STEP:
            break
        q = dict(q, **{name: q[name] + float(d) for name, d in zip(MOVED, step, strict=True)})
        made += 1
        learner.sink.log_event(f"closed loop, {pose}, correction {k + 1}: marker {np.linalg.norm(z):.1f} standard "
                               f"errors from its goal; joints moved by {np.round(step, 3).tolist()} rad")
        arm.move(above(learner, q) if pose == "above" else q, timeout=wait)
    return q, made


def closed_reach_and_grasp(learner: Learner, P: np.ndarray, game: str, hand: HandModel) -> GraspAttempt:
    """R1's answer for the toy at ``P`` (remembered from before the arm came: the arm hides it),
    corrected from the marker above the toy, then at the grasp pose; then the grasp as open loop."""
    cfg = hand.settings
    start = hand_above(learner, learner.joints.denormalise(learner.r1.predict(P[None])[0]))
    q, above_made = correct_arm(learner, hand, P, start, start, "above", cfg.corrections_above)
    learner.body.arm.move(q, timeout=learner.cfg.timing.arm_move_s)
    q, grasp_made = correct_arm(learner, hand, P, start, q, "grasp", cfg.corrections_grasp)
    attempt = close_and_lift(learner, q, game)
    attempt.P = [float(v) for v in P]
    attempt.corrections = above_made + grasp_made
    return attempt
