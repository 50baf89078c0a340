"""The fixation filter: a predicted saccade moves the estimate before any measurement, a look far
from the prediction is rejected and counted, and a look that misses the toy is bridged, so a
fixation the untracked eyes give up still succeeds."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from devlearn.perception.look import Eyes, Look, SaccadeModel
from devlearn.perception.tracking import ToyTrack
from devlearn.recording.telemetry import NullSink
from devlearn.runs.profile import SaccadeConfig, TrackingConfig, VisionConfig

FX = 100.0  # native focal length (px) of the fake eyes


def track() -> ToyTrack:
    return ToyTrack(measurement_rad=0.2 / FX, shift_error=0.2, shift_floor_rad=0.5 / FX, gate_sigma=4.0)


def test_a_predicted_saccade_moves_the_estimate_before_the_measurement_arrives():
    t = track()
    assert t.start([np.array([0.10, 0.05]), np.array([0.08, 0.05])]) == 2
    before = t.std_rad
    t.predict(np.array([-0.10, -0.05]))  # the move the saccade model expects to centre it
    assert np.allclose(t.offset, [-0.01, 0.0])  # where the toy should be now, nothing seen yet
    assert t.std_rad > 10 * before  # less sure: the shift is known to 20 %


def test_a_look_far_from_the_prediction_is_rejected_and_one_near_it_taken():
    t = track()
    t.start([np.array([0.10, 0.05]), np.array([0.08, 0.05])])
    t.predict(np.array([-0.10, -0.05]))
    estimate = t.offset
    assert t.update([np.array([0.15, 0.0]), None]) == (0, 1)  # 0.15 rad off: outside the 4-sigma gate
    assert np.allclose(t.offset, estimate)
    assert t.update([np.array([0.002, 0.001]), np.array([-0.019, 0.001])]) == (2, 0)
    assert np.allclose(t.offset, [-0.0085, 0.001], atol=5e-4)  # the looks, mostly: they are sharper


def test_an_eye_that_has_not_seen_the_toy_starts_uncertain_and_learns_from_its_first_look():
    t = track()
    assert t.start([np.array([0.02, 0.0]), None]) == 1
    assert t.kf.P[2, 2] > 100 * t.kf.P[0, 0]
    assert t.update([None, np.array([-0.05, 0.0])]) == (1, 0)  # 0.07 rad from the other eye: not gated
    assert abs(t.offsets()[1][0] + 0.05) < 1e-3


class World:
    """A target at fixed eye angles; the retinal offset is the target's direction minus the eyes'
    (a perfect pan-tilt geometry), and the disparity is a constant. ``hidden`` looks see nothing."""

    def __init__(self, target=(0.3, -0.5), hidden=()):
        self.target = np.array(target)
        self.head = {"pan": 0.0, "tilt": -0.4}
        self.hidden = set(hidden)
        self.looks = 0
        side = SimpleNamespace(cx=79.5, cy=59.5, fx=FX, fy=FX)
        self.camera_model = SimpleNamespace(left=side, right=side)

    def move(self, goal, timeout, tolerance):
        self.head = dict(goal)

    def look(self) -> Look:
        self.looks += 1
        frame = SimpleNamespace(head=dict(self.head))
        if self.looks in self.hidden:
            return Look(frame, None, None, None, None, (None, None))
        o = self.target - np.array([self.head["pan"], self.head["tilt"]])
        left, right = o + [0.025, 0.0], o - [0.025, 0.0]
        return Look(frame, object(), object(), o, 0.05, (left, right))


def eyes(world: World, tracking: bool) -> Eyes:
    model = SaccadeModel()
    rng = np.random.default_rng(0)
    for _ in range(200):  # babbled in this world: a move m shifts every target by -m
        before, move = rng.uniform(-0.4, 0.4, 2), rng.normal(0, 0.2, 2)
        model.learn(move, before, before - move, rng.uniform(-0.9, -0.2))
    e = Eyes(world, FX, VisionConfig(), SaccadeConfig(), TrackingConfig(enabled=tracking), NullSink(), model)
    e.look = world.look
    return e


def test_a_fixation_coasts_through_a_look_that_misses_the_toy():
    tracked, untracked = eyes(World(hidden={2}), True), eyes(World(hidden={2}), False)
    fix = tracked.fixate()
    assert fix.ok and np.allclose(fix.P, [0.3, -0.5, 0.05], atol=1e-4)
    assert (tracked.stats.coasted, tracked.stats.recovered, tracked.stats.failed) == (1, 1, 0)
    assert not untracked.fixate().ok and untracked.stats.failed == 1  # each look alone: lost


def test_a_toy_that_really_moved_is_looked_at_twice_and_tracked_anew():
    world = World(target=(0.02, -0.4))  # a small saccade away: its shift is well predicted
    e = eyes(world, True)
    original = world.look

    def look():
        if world.looks == 1:  # the caretaker nudged the toy after the first look
            world.target = world.target + [0.1, 0.0]
        return original()

    e.look = look
    fix = e.fixate()
    assert fix.ok and np.allclose(fix.P[:2], [0.12, -0.4], atol=1e-4)
    assert e.stats.rejected == 4  # both eyes of the look after the saccade, and of the second look
