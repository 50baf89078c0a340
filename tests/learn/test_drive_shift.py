"""The drive-shift model learns where a drive moves a fixated toy, from walk steps alone."""

from __future__ import annotations

import numpy as np

from devlearn.learning.drive_shift import DriveShiftModel

R, TRACK, HEAD_HEIGHT, BASELINE = 0.04, 0.2, 0.3, 0.06


def visual_position(toy: np.ndarray) -> np.ndarray:
    """(pan, tilt, disparity) of a floor point in the chassis frame, seen from a head above the
    axle: the geometry the learner is never told."""
    x, y = toy
    ground = np.hypot(x, y)
    return np.array([np.arctan2(y, x), -np.arctan2(HEAD_HEIGHT, ground), BASELINE / np.hypot(ground, HEAD_HEIGHT)])


def drive(toy: np.ndarray, wheels: np.ndarray) -> np.ndarray:
    """The toy in the chassis frame after a differential drive (arc of the two wheel turns)."""
    turn = R * (wheels[1] - wheels[0]) / TRACK
    advance = R * (wheels[0] + wheels[1]) / 2
    heading = turn / 2  # chord of the arc
    moved = toy - advance * np.array([np.cos(heading), np.sin(heading)])
    c, s = np.cos(-turn), np.sin(-turn)
    return np.array([[c, -s], [s, c]]) @ moved


def walk_steps(rng: np.random.Generator, n: int):
    for _ in range(n):
        bearing, ground = rng.uniform(-0.4, 0.4), rng.uniform(0.35, 0.9)
        toy = ground * np.array([np.cos(bearing), np.sin(bearing)])
        wheels = rng.uniform(1.0, 4.0) + rng.uniform(-1.2, 1.2, 2)
        yield visual_position(toy), wheels, visual_position(drive(toy, wheels))


def test_it_predicts_where_a_drive_moved_the_toy_far_better_than_staying_put():
    rng = np.random.default_rng(3)
    model = DriveShiftModel()
    assert not model.ready
    for before, wheels, after in walk_steps(rng, 40):
        model.learn(before, wheels, after)
    assert model.ready
    stay, predicted = [], []
    for before, wheels, after in walk_steps(rng, 200):
        stay.append(np.abs(after[:2] - before[:2]).max())
        predicted.append(np.abs(after[:2] - model.predict(before, wheels)).max())
    # The view is 60 degrees wide: staying put loses toys that moved by tenths of a radian; the
    # model's error is a few hundredths, well inside the view.
    assert np.median(stay) > 0.1
    assert np.percentile(predicted, 95) < 0.05
    assert np.median(predicted) < 0.2 * np.median(stay)


def test_state_round_trips():
    rng = np.random.default_rng(4)
    model = DriveShiftModel()
    for before, wheels, after in walk_steps(rng, 10):
        model.learn(before, wheels, after)
    copy = DriveShiftModel()
    copy.load_state_dict(model.state_dict())
    before, wheels, _ = next(walk_steps(rng, 1))
    assert np.array_equal(copy.predict(before, wheels), model.predict(before, wheels))
    assert copy.updates == model.updates == 10
