"""The robot watches its own hand: the loop closed on the hand marker, the paper's future work ("a
close-loop method may be used to improve the success rate of grasping").

The robot learns what its marker looks like from what moves when its arm moves, and where the
marker appears when the hand is right for a toy, by revisiting the near-body stage's own put-down
poses without a toy. A grasp then starts from R1's open-loop answer and corrects the arm until the
marker appears there, by R1's local Jacobian. The curriculum's learning stays the paper's: only the
skills that use the learned maps call this module (docs/learner.md, "Closing the loop").
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from devlearn.errors import LearningError
from devlearn.learning.learner import Learner
from devlearn.learning.skills import GraspAttempt, close_and_lift, hand_above, park_arm
from devlearn.perception.appearance import HUE_PERIOD, AppearanceError, ToyAppearance
from devlearn.perception.vision import BallDetector

# How far the shoulder turns from home while the eyes watch what moves (rad).
SHOULDER_SWING = 0.3
# Fewest revisited poses at which the marker must be seen for the offsets to be fitted.
MIN_POSES = 6
POSES = ("above", "grasp")  # the hand above the toy (elbow raised), and where it closes


@dataclass
class HandModel:
    """What the robot knows of its hand: the marker's colour, and where the marker appears (minus the
    toy, normalised visual space) when the hand is right for a toy at ``P``: an affine map of ``P``
    for each pose, fitted to the revisited poses, with the rms of the fit."""

    appearance: ToyAppearance
    offsets: dict[str, np.ndarray]  # pose -> (4, 3): [P, 1] @ W = marker minus toy
    rms: dict[str, float]
    poses: int

    @property
    def detector(self) -> BallDetector:
        return BallDetector(colour=self.appearance)

    def goal(self, P: np.ndarray, pose: str) -> np.ndarray:
        """Where the marker should appear for the toy at ``P`` (normalised visual space)."""
        return P + np.append(P, 1.0) @ self.offsets[pose]

    def summary(self) -> dict:
        return {"marker_hue_deg": 2 * self.appearance.hue, "poses": self.poses,
                "rms": {k: round(v, 5) for k, v in self.rms.items()}}


def learn_marker_appearance(learner: Learner) -> ToyAppearance:
    """The hand at home is in view of the eyes at home: turn the shoulder and learn the colour that
    moved nearest the configured one. Raises LearningError when the marker was not seen moving or is
    not seen by both eyes afterwards."""
    body = learner.body
    marker = body.marker
    if marker is None:
        raise LearningError("closed loop: the robot has no hand marker (robot.marker in its config)")
    seed_hue = colorsys.rgb_to_hsv(*marker.color)[0] * HUE_PERIOD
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


def above(learner: Learner, q: dict[str, float]) -> dict[str, float]:
    """The pose above the grasp pose ``q``, as skills.hand_above reaches it."""
    return dict(q, elbow=q["elbow"] + learner.cfg.grasp.approach_elbow)


def learn_hand(learner: Learner) -> HandModel:
    """The marker's colour, then its offsets from a toy at a right grasp, from ``calibration_poses``
    near-body samples spread over the pool: at each, the eyes turn to where the toy lay, the open hand
    goes above and down to the joints that put the toy there, and the eyes fixate the marker."""
    appearance = learn_marker_appearance(learner)
    detector = BallDetector(colour=appearance)
    pool = learner.pools["near_body"]
    if len(pool) < MIN_POSES:
        raise LearningError(f"closed loop: the near-body pool has {len(pool)} samples (need {MIN_POSES})")
    X, Y = np.array(pool.inputs), np.array(pool.outputs)
    n = min(learner.cfg.closed_loop.calibration_poses, len(X))
    wait = learner.cfg.timing.arm_move_s
    learner.body.playground.remove_toys()
    toys, seen = [], {pose: [] for pose in POSES}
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
            seen["above"].append(m_above - P)
            seen["grasp"].append(m_grasp - P)
    park_arm(learner)
    if len(toys) < MIN_POSES:
        raise LearningError(f"closed loop: the hand marker was seen at {len(toys)} of {n} near-body poses "
                            f"(need {MIN_POSES}); see docs/hardware.md, 'The hand marker'")
    A = np.column_stack([np.array(toys), np.ones(len(toys))])
    offsets, rms = {}, {}
    for pose in POSES:
        D = np.array(seen[pose])
        offsets[pose] = np.linalg.lstsq(A, D, rcond=None)[0]
        rms[pose] = float(np.sqrt(np.mean(np.sum((A @ offsets[pose] - D) ** 2, axis=1))))
    hand = HandModel(appearance, offsets, rms, len(toys))
    learner.sink.log_event(f"hand learned from {len(toys)} of {n} near-body poses: marker offset rms "
                           f"{rms['above']:.4f} above, {rms['grasp']:.4f} at the grasp")
    return hand


def r1_jacobian(learner: Learner, P: np.ndarray, h: float = 0.01) -> np.ndarray:
    """dq/dP of R1 at ``P`` (rad per normalised visual unit), one row per arm joint, by central
    differences on the network's own output (not clipped to the joint ranges, so it does not vanish
    at an edge)."""
    spans = np.array([s.span for s in learner.joints.specs])
    cols = [(learner.r1.predict((P + e)[None])[0] - learner.r1.predict((P - e)[None])[0]) / (2 * h)
            for e in np.eye(3) * h]
    return np.column_stack(cols) * spans[:, None]


def correct_arm(learner: Learner, hand: HandModel, P: np.ndarray, q: dict[str, float], pose: str,
                limit: int) -> tuple[dict[str, float], int]:
    """At ``pose``, up to ``limit`` corrections: look at the marker, and move the arm by R1's
    Jacobian times the marker's visual error from its goal. Returns the corrected grasp joints and
    how many corrections were made; a marker not seen ends the corrections."""
    cfg = learner.cfg.closed_loop
    J = r1_jacobian(learner, P)
    goal, detector = hand.goal(P, pose), hand.detector
    weight = np.array([1.0, 1.0, cfg.disparity_weight])
    arm, wait = learner.body.arm, learner.cfg.timing.arm_move_s
    made = 0
    for k in range(limit):
        m = look_at_marker(learner, detector)
        if m is None:
            learner.sink.log_event(f"closed loop, {pose}: the marker is not in view; the grasp goes on as it is",
                                   "WARN")
            break
        error = (m - goal) * weight
        learner.sink.log_scalar(f"closed_loop/{pose}_error", float(np.linalg.norm(error)))
        if np.linalg.norm(error) <= cfg.tolerance:
            break
        step = np.clip(-J @ error, -cfg.max_correction, cfg.max_correction)
        q = {s.name: q[s.name] + (float(d) if s.name != "gripper" else 0.0)
             for s, d in zip(learner.joints.specs, step, strict=True)}
        made += 1
        learner.sink.log_event(f"closed loop, {pose}, correction {k + 1}: marker {np.linalg.norm(error):.4f} "
                               f"from its goal; joints moved by {np.round(step[:3], 3).tolist()} rad")
        arm.move(above(learner, q) if pose == "above" else q, timeout=wait)
    return q, made


def closed_reach_and_grasp(learner: Learner, P: np.ndarray, game: str, hand: HandModel) -> GraspAttempt:
    """R1's answer for the toy at ``P`` (remembered from before the arm came: the arm hides it),
    corrected from the marker above the toy, then at the grasp pose; then the grasp as open loop."""
    cfg = learner.cfg.closed_loop
    q = hand_above(learner, learner.joints.denormalise(learner.r1.predict(P[None])[0]))
    q, above_made = correct_arm(learner, hand, P, q, "above", cfg.corrections_above)
    learner.body.arm.move(q, timeout=learner.cfg.timing.arm_move_s)
    q, grasp_made = correct_arm(learner, hand, P, q, "grasp", cfg.corrections_grasp)
    attempt = close_and_lift(learner, q, game)
    attempt.P = [float(v) for v in P]
    attempt.corrections = above_made + grasp_made
    return attempt
