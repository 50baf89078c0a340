"""The toy's colour, learned from what appeared when a toy was put in the hand: any hue, a dim or
bright room, a distractor of another colour, a model that follows the toy, and the one line when
the toy could not be seen."""

from __future__ import annotations

import colorsys
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from devlearn.errors import LearningError
from devlearn.learning.skills import APPEARANCE_TRIES, learn_toy_appearance
from devlearn.perception.appearance import AppearanceError, ToyAppearance
from devlearn.perception.vision import BallDetector

W, H = 160, 120
FLOOR = (90, 107, 128)
ARM_BLUE = (51, 89, 191)
FINGER_RED = (191, 38, 38)


def rgb_of(hue_deg: float, value: float = 0.9) -> tuple[int, int, int]:
    return tuple(int(255 * c) for c in colorsys.hsv_to_rgb(hue_deg / 360, 1.0, value))


def scene(rng, toy=None, toy_hue=0.0, fingers_closed=False, distractor=None, brightness=1.0) -> np.ndarray:
    """A floor, the blue arm, the red fingers (open or closed), optionally a toy disc and a distractor
    disc (centre (u, v), hue in degrees), a brightness gain and sensor noise."""
    img = np.zeros((H, W, 3), np.float32)
    img[:] = FLOOR
    img[60:120, 74:86] = ARM_BLUE
    gap = 5 if fingers_closed else 9
    img[50:58, 80 - gap - 2:80 - gap] = FINGER_RED
    img[50:58, 80 + gap:80 + gap + 2] = FINGER_RED
    for centre, hue in ((toy, toy_hue), (distractor, (toy_hue + 180) % 360)):
        if centre is not None:
            cv2.circle(img, centre, 5, rgb_of(hue), -1, lineType=cv2.LINE_AA)
    img = img * brightness + rng.normal(0, 3, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def learned(hue: float, seed: int = 0) -> ToyAppearance:
    rng = np.random.default_rng(seed)
    before = [scene(rng), scene(rng)]
    after = [scene(rng, (80, 53), hue, fingers_closed=True), scene(rng, (78, 53), hue, fingers_closed=True)]
    return ToyAppearance.learn(before, after, min_pixels=12)


def hue_error(model: ToyAppearance, hue_deg: float) -> float:
    d = abs(model.hue * 2 - hue_deg) % 360
    return min(d, 360 - d)


@pytest.mark.parametrize("hue", [0, 30, 60, 90, 120, 150, 180, 270, 300, 330])
def test_any_hue_is_learned_and_found_beside_a_distractor_of_another(hue):
    """Even a toy of the fingers' red: its pixels are new where the toy was put. (Not the arm's blue,
    210-240 degrees here: the arm is then the largest blob of the toy's colour. The sim's seeded toy
    hues keep away from the robot's own colours; docs/results/appearance.md measures the circle.)"""
    model = learned(hue)
    assert hue_error(model, hue) < 8
    rng = np.random.default_rng(1)
    det = BallDetector(colour=model).detect(scene(rng, (40, 90), hue, distractor=(120, 90)))
    assert det is not None and abs(det.u - 40) < 1.5 and abs(det.v - 90) < 1.5


@pytest.mark.parametrize("brightness", [0.6, 1.0, 1.5])
@pytest.mark.parametrize("hue", [50, 140, 300])
def test_a_dimmer_or_brighter_room_does_not_hide_the_toy(hue, brightness):
    model = learned(hue)
    rng = np.random.default_rng(2)
    det = BallDetector(colour=model).detect(scene(rng, (40, 90), hue, distractor=(120, 90), brightness=brightness))
    assert det is not None and abs(det.u - 40) < 1.5


def test_nothing_seen_where_the_toy_was_put_is_an_error_that_says_so():
    rng = np.random.default_rng(3)
    before, after = [scene(rng)], [scene(rng)]  # the toy is not in view (or too dark to show)
    with pytest.raises(AppearanceError, match="changed|new colour"):
        ToyAppearance.learn(before, after, min_pixels=12)
    grey = [scene(rng, (80, 53), 0.0)]
    grey[0][40:66, 66:94] = np.clip(before[0][40:66, 66:94].astype(int) + 60, 0, 255)  # brighter, no colour
    with pytest.raises(AppearanceError):
        ToyAppearance.learn(before, grey, min_pixels=12)


def test_the_model_follows_a_toy_whose_colour_drifts():
    model = learned(100)
    rng = np.random.default_rng(4)
    for _ in range(60):  # the light turns warmer: the toy now looks 10 degrees off
        model.adapt(scene(rng, (40, 90), 110), 40, 90, 5, rate=0.05)
    assert hue_error(model, 110) < 2.5 and model.adapted == 60
    again = ToyAppearance.from_state_dict(model.state_dict())
    assert again == model


class FakePlayground:
    """Puts a toy in the hand that the eyes see only from try ``seen_from`` on."""

    def __init__(self, seen_from: int):
        self.seen_from, self.placed, self.removed = seen_from, 0, 0

    def place_in_gripper(self):
        self.placed += 1

    def remove_toys(self):
        self.removed += 1


class FakeHead:
    def __init__(self, playground, rng):
        self.playground, self.rng = playground, rng

    def capture(self):
        shown = self.playground.placed >= self.playground.seen_from
        img = scene(self.rng, (80, 53) if shown else None, 200.0, fingers_closed=self.playground.placed > 0)
        return SimpleNamespace(left=img, right=img.copy())


def fake_learner(seen_from: int):
    from devlearn.perception.look import Eyes, SaccadeModel
    from devlearn.recording.telemetry import NullSink
    from devlearn.runs.profile import SaccadeConfig, TrackingConfig, VisionConfig

    events = []
    playground = FakePlayground(seen_from)
    head = FakeHead(playground, np.random.default_rng(5))
    body = SimpleNamespace(head=head, playground=playground, resolution=(40, 30), go_home=lambda: True)
    body.set_resolution = lambda size: setattr(body, "resolution", size)
    sink = NullSink()
    sink.log_event = lambda text, level="INFO": events.append((level, text))
    eyes = Eyes(SimpleNamespace(camera_model=None), 100.0, VisionConfig(), SaccadeConfig(), TrackingConfig(), sink,
                SaccadeModel(100.0))
    return SimpleNamespace(body=body, eyes=eyes, sink=sink), events


def test_a_toy_not_seen_gets_one_line_and_is_asked_for_again(caplog):
    learner, events = fake_learner(seen_from=2)
    model = learn_toy_appearance(learner)
    assert hue_error(model, 200) < 8 and learner.eyes.appearance is model
    assert learner.body.playground.placed == 2  # asked again after the first
    warnings = [t for level, t in events if level == "WARN"]
    assert len(warnings) == 1 and "\n" not in warnings[0] and "colour unlike the floor" in warnings[0]
    assert learner.body.resolution == (40, 30)  # the acuity constraint is back in force


def test_a_toy_never_seen_stops_the_run_with_what_to_change():
    learner, events = fake_learner(seen_from=99)
    with pytest.raises(LearningError, match="^appearance: the toy put in the hand was not seen") as e:
        learn_toy_appearance(learner)
    assert "\n" not in str(e.value)
    assert learner.body.playground.placed == APPEARANCE_TRIES
    assert learner.eyes.appearance is None and not learner.eyes.knows_toy


def test_eyes_refuse_to_look_before_the_toy_was_shown():
    learner, _ = fake_learner(seen_from=1)
    with pytest.raises(LearningError, match="no toy colour learned yet"):
        learner.eyes.look()
