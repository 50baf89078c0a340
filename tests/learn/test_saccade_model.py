import numpy as np

from devlearn.perception.look import SaccadeModel


def true_move(offset, tilt):
    """A made-up eye: a pan turn shifts the image less when the head is tilted, and the optics bend."""
    ox, oy = offset
    return np.array([-np.arctan(ox) / np.cos(tilt), -np.arctan(oy) * (1 + 0.1 * ox * ox)])


def test_learns_to_centre_a_target_from_babbling():
    rng = np.random.default_rng(0)
    model = SaccadeModel(prior=100.0)
    before = np.mean([np.linalg.norm(true_move(rng.uniform(-0.4, 0.4, 2), -0.6)) for _ in range(50)])
    for _ in range(150):
        tilt = rng.uniform(-0.9, -0.3)
        start, end = rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.4, 0.4, 2)
        # The move that takes a target from `start` to `end` is the difference of the centring moves.
        move = true_move(start, tilt) - true_move(end, tilt)
        model.learn(move, start, end, tilt)
    errors = []
    for _ in range(100):
        tilt, offset = rng.uniform(-0.9, -0.3), rng.uniform(-0.4, 0.4, 2)
        errors.append(np.linalg.norm(model.predict(offset, tilt) - true_move(offset, tilt)))
    assert model.updates == 150
    assert np.mean(errors) < 0.05 * before  # residual under 5 % of the offsets it has to cancel


def test_state_round_trip():
    model = SaccadeModel()
    model.learn(np.array([0.1, -0.2]), np.array([0.2, 0.1]), np.array([0.0, 0.05]), -0.5)
    clone = SaccadeModel()
    clone.load_state_dict(model.state_dict())
    offset = np.array([0.1, 0.1])
    assert np.allclose(clone.predict(offset, -0.4), model.predict(offset, -0.4)) and clone.updates == 1
