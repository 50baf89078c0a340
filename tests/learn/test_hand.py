"""The robot's own hand: the marker's colour learned from what moves with the arm, where the marker
should appear for a toy, the Jacobian a correction inverts, and a correction that brings a hand that
is off back to where the marker says it should be."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from devlearn.learning import hand as hand_module
from devlearn.learning.hand import MOVED, HandModel, configured_colour, quadratic
from devlearn.perception.appearance import AppearanceError, ToyAppearance
from robot_hal import HandMarker

from .test_appearance import ARM_BLUE, FINGER_RED, FLOOR, H, W, rgb_of


def arm_scene(rng, shift: int) -> np.ndarray:
    """The blue arm, the red fingers and a cyan marker, all moved ``shift`` px to the right."""
    img = np.zeros((H, W, 3), np.float32)
    img[:] = FLOOR
    img[60:120, 74 + shift:86 + shift] = ARM_BLUE
    img[50:58, 70 + shift:72 + shift] = FINGER_RED
    img[50:58, 88 + shift:90 + shift] = FINGER_RED
    cv2.circle(img, (96 + shift, 62), 5, rgb_of(180), -1, lineType=cv2.LINE_AA)
    img += rng.normal(0, 3, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def moved_pair(seed: int = 0):
    rng = np.random.default_rng(seed)
    return [arm_scene(rng, 0), arm_scene(rng, 0)], [arm_scene(rng, 14), arm_scene(rng, 14)]


def test_the_marker_is_the_moving_colour_nearest_the_configured_one():
    before, after = moved_pair()
    marker = ToyAppearance.learn_moving(before, after, seed_hue=configured_colour(HandMarker()).hue, min_pixels=12)
    assert abs(2 * marker.hue - 180) < 8, "the cyan marker, not the blue arm or the red fingers, which moved too"
    mask = marker.mask(cv2.cvtColor(after[0], cv2.COLOR_RGB2HSV))
    ys, xs = np.nonzero(mask)
    assert len(xs) > 40 and abs(xs.mean() - 110) < 2 and abs(ys.mean() - 62) < 2


def test_a_configured_colour_nothing_moving_has_is_an_error_that_says_so():
    before, after = moved_pair()
    with pytest.raises(AppearanceError, match=r"pixels near hue 60 deg moved with the arm \(need 12\)"):
        ToyAppearance.learn_moving(before, after, seed_hue=30.0, min_pixels=12)


def synthetic_hand(n: int = 40, seed: int = 0) -> tuple[HandModel, callable]:
    """A hand whose marker appears where a known smooth function of the joints puts it, with toys
    where the joints are right for them, measured with a little noise."""
    rng = np.random.default_rng(seed)

    def marker_at(q: np.ndarray) -> np.ndarray:
        s, e, w = q.T
        return np.column_stack([0.5 + 0.4 * s, 0.6 - 0.3 * e + 0.05 * w + 0.1 * e * e, 0.5 + 0.2 * e + 0.1 * w])

    joints = rng.uniform([-0.7, -0.2, 0.3], [0.7, 0.1, 1.9], (n, 3))
    markers = marker_at(joints)
    toys = markers - np.array([0.0, 0.05, 0.1]) - 0.02 * markers[:, [0]]  # a smooth offset
    noise = lambda: rng.normal(0, 0.001, (n, 3))  # noqa: E731
    model = HandModel(configured_colour(HandMarker()), toys + noise(), joints,
                      {"above": markers + noise(), "grasp": markers + noise()}, np.full(3, 0.1))
    return model, marker_at


def test_the_goal_is_where_the_marker_appears_at_a_right_grasp():
    model, marker_at = synthetic_hand()
    q = np.array([[0.2, -0.05, 1.0]])
    truth = marker_at(q)[0]
    toy = truth - np.array([0.0, 0.05, 0.1]) - 0.02 * truth[0]
    assert np.abs(model.goal(toy, "grasp") - truth).max() < 0.004
    assert np.all(model.goal_rms["grasp"] < 0.004), "the leave-one-out error is the noise's size"


def test_the_forward_model_gives_the_marker_jacobian():
    model, marker_at = synthetic_hand()
    q = {"shoulder": 0.1, "elbow": -0.05, "wrist": 1.2}
    x = np.array([[q[n] for n in MOVED]])
    h = 1e-4
    truth = np.column_stack([(marker_at(x + e) - marker_at(x - e))[0] / (2 * h) for e in np.eye(3) * h])
    np.testing.assert_allclose(model.jacobian(q, "grasp"), truth, atol=0.01)
    assert quadratic(x).shape == (1, 10)


class FakeArm:
    """An arm whose marker appears where ``marker_at`` says; every move is recorded."""

    def __init__(self, marker_at):
        self.marker_at, self.q, self.moves = marker_at, None, []

    def move(self, targets, timeout=None, **_):
        self.q = dict(targets)
        self.moves.append(self.q)


def test_a_correction_brings_the_marker_to_its_goal(monkeypatch):
    """The arm starts 0.15 rad off in elbow and wrist; three corrections at the grasp pose bring the
    marker's pan and tilt to within the tolerance of its goal, each through the arm's move."""
    from types import SimpleNamespace

    from devlearn.runs.profile import ClosedLoopConfig

    model, marker_at = synthetic_hand()
    arm = FakeArm(marker_at)
    right = {"shoulder": 0.2, "elbow": -0.05, "wrist": 1.0, "gripper": 1.0}
    truth = marker_at(np.array([[right[n] for n in MOVED]]))[0]
    toy = truth - np.array([0.0, 0.05, 0.1]) - 0.02 * truth[0]
    events = []
    model.settings = ClosedLoopConfig(corrections_grasp=3)
    learner = SimpleNamespace(cfg=SimpleNamespace(timing=SimpleNamespace(arm_move_s=1.0), grasp=None),
                              body=SimpleNamespace(arm=arm),
                              sink=SimpleNamespace(log_event=lambda text, level="INFO": events.append(text),
                                                   log_scalar=lambda *a: None))
    start = dict(right, elbow=right["elbow"] + 0.15, wrist=right["wrist"] - 0.15)
    arm.q = start
    monkeypatch.setattr(hand_module, "look_at_marker",
                        lambda learner, detector: marker_at(np.array([[arm.q[n] for n in MOVED]]))[0])
    q, made = hand_module.correct_arm(learner, model, toy, start, start, "grasp", 3)
    assert 1 <= made <= 3 and len(arm.moves) == made
    seen = lambda joints: marker_at(np.array([[joints[n] for n in MOVED]]))[0]  # noqa: E731
    off = np.linalg.norm((seen(q) - truth)[:2])
    assert off < 0.005 and off < 0.2 * np.linalg.norm((seen(start) - truth)[:2])
    assert q["gripper"] == 1.0, "a correction never moves the gripper"
    assert all("correction" in e for e in events)
