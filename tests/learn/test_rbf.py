import math

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from devlearn.learning.rbf import RBFNetwork


def smooth_map(X):
    x, y, z = X.T
    return np.stack([
        0.5 + 0.4 * np.sin(2.0 * x - 1.0 + 0.5 * y),
        0.5 + 0.35 * np.cos(1.5 * y + 0.8 * z) * (0.6 + 0.4 * x),
        0.3 + 0.5 * x * z + 0.15 * np.sin(3 * y),
        0.5 + 0.3 * np.tanh(2 * (z - 0.5)) + 0.1 * x * y,
    ], 1)


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(42)
    X, Xt = rng.random((600, 3)), rng.random((200, 3))
    return X, smooth_map(X), Xt, smooth_map(Xt)


def test_kernel_is_gaussian_of_eq3():
    net = RBFNetwork(2, width=0.5, learning_rate=0.1, seed=0)
    net.init(np.array([[0.0, 0, 0], [0.0, 0, 0], [1.0, 1, 1], [1.0, 1, 1]]), n_out=1)
    x = np.array([[0.2, 0.3, 0.4]])
    phi = net.features(x)[0]
    expected = [math.exp(-np.sum((x[0] - c) ** 2) / (2 * 0.25)) for c in net.centres]
    np.testing.assert_allclose(phi, expected, rtol=1e-12)
    # Eq. 2: output is the weighted sum of kernels (+ bias).
    np.testing.assert_allclose(net.predict(x)[0], phi @ net.weights + net.bias)


def test_centres_come_from_kmeans_and_weights_start_small(data):
    X, Y, _, _ = data
    net = RBFNetwork(8, 0.3, 0.5, seed=3).init(X, Y)
    assert net.centres.shape == (8, 3) and net.weights.shape == (8, 4) and net.bias.shape == (4,)
    # K-means centres lie inside the data's hull-ish box and are distinct.
    assert np.all(net.centres > 0) and np.all(net.centres < 1)
    assert len({tuple(np.round(c, 6)) for c in net.centres}) == 8
    assert np.abs(net.weights).max() < 0.1


def test_learns_smooth_3d_to_4d_map(data):
    X, Y, Xt, Yt = data
    net = RBFNetwork(40, 0.3, 0.5, seed=0, momentum=0.9, lr_scale="lipschitz")
    errors = net.fit(X, Y, epochs=60, batch_size=64)
    assert len(errors) == 60 and net.epochs_trained == 60
    assert errors[-1] < errors[0]
    assert net.mae(Xt, Yt) < 0.03
    # The constant predictor is far worse, so the network learned the map and not the mean.
    assert np.abs(Yt - Y.mean(0)).mean() > 0.1


def test_paper_settings_plain_gradient_descent_decreases_error(data):
    X, Y, Xt, Yt = data
    net = RBFNetwork(6, math.sqrt(5), 0.1, seed=0).init(X, Y)
    before = net.mae(Xt, Yt)
    mse = []
    for _ in range(50):
        net.train_epoch(X, Y)
        mse.append(np.mean((net.predict(X) - Y) ** 2))
    # Full-batch GD with a step below 2/L never increases the loss it descends (the MSE).
    assert np.all(np.diff(mse) <= 1e-12)
    assert net.mae(Xt, Yt) < before / 2


def test_centre_and_width_training_flag_moves_them(data):
    X, Y, Xt, Yt = data
    fixed = RBFNetwork(10, 0.3, 0.5, seed=0, lr_scale="lipschitz").init(X, Y)
    moving = RBFNetwork(10, 0.3, 0.5, seed=0, lr_scale="lipschitz", train_centres=True).init(X, Y)
    c0, w0 = moving.centres.copy(), moving.width
    for _ in range(30):
        fixed.train_epoch(X, Y, 32)
        moving.train_epoch(X, Y, 32)
    assert not np.allclose(moving.centres, c0) and moving.width != w0
    np.testing.assert_array_equal(fixed.centres, RBFNetwork(10, 0.3, 0.5, seed=0).init(X, Y).centres)
    assert moving.mae(Xt, Yt) < fixed.mae(Xt, Yt)


def test_deterministic_for_a_seed(data):
    X, Y, Xt, _ = data
    a = RBFNetwork(20, 0.3, 0.3, seed=7, momentum=0.5)
    b = RBFNetwork(20, 0.3, 0.3, seed=7, momentum=0.5)
    ea, eb = a.fit(X, Y, 5, batch_size=50), b.fit(X, Y, 5, batch_size=50)
    assert ea == eb
    np.testing.assert_array_equal(a.predict(Xt), b.predict(Xt))
    c = RBFNetwork(20, 0.3, 0.3, seed=8, momentum=0.5)
    c.fit(X, Y, 5, batch_size=50)
    assert not np.array_equal(a.predict(Xt), c.predict(Xt))


@pytest.mark.parametrize(("batch", "momentum"), [(32, 0.0), (32, 0.9), (1, 0.9)])
def test_an_epoch_learns_the_bits_of_one_batch_at_a_time(data, batch, momentum):
    """The epoch computes every sample's activations once; each step must get the bits it would
    compute from its own mini-batch, one-sample batches included (577 = 18 x 32 + 1)."""
    X, Y = data[0][:577], data[1][:577]
    fast = RBFNetwork(6, 2.2, 0.5, seed=5, momentum=momentum, lr_scale="lipschitz").init(X, Y)
    by_batch = RBFNetwork.from_state_dict(fast.state_dict())
    for _ in range(3):
        fast.train_epoch(X, Y, batch_size=batch)
        order = by_batch.rng.permutation(len(X))
        for s in range(0, len(X), batch):
            idx = order[s:s + batch]
            by_batch._step(X[idx], Y[idx])  # activations from the batch itself
        np.testing.assert_array_equal(fast.weights, by_batch.weights)
        np.testing.assert_array_equal(fast.bias, by_batch.bias)


def test_save_load_round_trip_and_resume(tmp_path, data):
    X, Y, Xt, _ = data
    net = RBFNetwork(16, 0.3, 0.01, seed=1, optimizer="adam")
    net.fit(X, Y, 3, batch_size=100)
    path = tmp_path / "r1.npz"
    net.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["r1.npz"]  # no temp file left behind
    loaded = RBFNetwork.load(path)
    np.testing.assert_array_equal(loaded.predict(Xt), net.predict(Xt))
    # Optimiser and RNG state travel too: training on continues identically.
    assert loaded.train_epoch(X, Y, 100) == net.train_epoch(X, Y, 100)
    np.testing.assert_array_equal(loaded.predict(Xt), net.predict(Xt))
    single = net.predict(Xt[0])
    assert single.shape == (4,)
    np.testing.assert_array_equal(single, net.predict(Xt[:1])[0])


def test_init_without_targets_sizes_the_output_layer_at_first_epoch(data):
    X, Y, Xt, _ = data
    lazy = RBFNetwork(12, 0.3, 0.5, seed=4).init(X)
    with pytest.raises(RuntimeError, match="no output layer"):
        lazy.predict(Xt)
    eager = RBFNetwork(12, 0.3, 0.5, seed=4).init(X, Y)
    assert lazy.train_epoch(X, Y, 64) == eager.train_epoch(X, Y, 64)
    np.testing.assert_array_equal(lazy.predict(Xt), eager.predict(Xt))


def test_continues_on_a_new_pool_with_a_rescaled_step(data):
    X, Y, Xt, Yt = data
    # Centres placed on a pool covering only part of the space, then training moves on to the full pool.
    net = RBFNetwork(40, 0.3, 0.5, seed=0, momentum=0.9, lr_scale="lipschitz").init(X * 0.5, Y)
    s0 = net.step_scale
    assert net.update_step_scale(X) != s0  # a wider input spread changes the Gram matrix
    before = net.mae(Xt, Yt)
    net.fit(X, Y, 40, batch_size=64)
    # Stable and learning, though centres from the narrow pool cover the full space less well.
    assert net.mae(Xt, Yt) < min(0.08, before / 4)


def test_warm_start_is_least_squares(data):
    X, Y, Xt, Yt = data
    net = RBFNetwork(40, 0.3, 0.1, seed=0).init(X, Y, warm_start=True)
    assert net.mae(Xt, Yt) < 0.03


def test_conjugate_gradient_reaches_the_least_squares_fit_that_descent_approaches_slowly(data):
    X, Y, Xt, Yt = data
    X, Y = X[:, :2] * [1.0, 0.1], Y  # a thin slab, like the near-body toys: an ill-conditioned Gram matrix
    best = RBFNetwork(12, 0.3, 0.1, seed=0).init(X, Y, warm_start=True)
    optimum = np.mean((best.predict(X) - Y) ** 2)
    cg = RBFNetwork(12, 0.3, 0.1, seed=0, optimizer="cg").init(X, Y)
    gd = RBFNetwork(12, 0.3, 0.5, seed=0, momentum=0.9, lr_scale="lipschitz").init(X, Y)
    mse = []
    # On one BLAS thread, as every devlearn process: at a condition number of ~1e12 the sums' order
    # moves where 60 epochs end (2.1 % above the optimum on one thread, under 2 % on two).
    with threadpool_limits(1):
        for _ in range(60):
            cg.train_epoch(X, Y)
            gd.train_epoch(X, Y)
            mse.append(np.mean((cg.predict(X) - Y) ** 2))
    # An exact line search never increases the quadratic loss; 60 epochs come within 5 % of its
    # minimum, where descent stays 50 % above it.
    assert np.all(np.diff(mse) <= 1e-12)
    assert mse[-1] <= optimum * 1.05
    assert np.mean((gd.predict(X) - Y) ** 2) > 1.5 * optimum
    # Its direction is part of the state: a reloaded network continues identically.
    loaded = RBFNetwork.from_state_dict(cg.state_dict())
    assert loaded.train_epoch(X, Y) == cg.train_epoch(X, Y)
    with pytest.raises(ValueError, match="full batches"):
        cg.train_epoch(X, Y, batch_size=32)
    with pytest.raises(ValueError, match="output layer only"):
        RBFNetwork(12, 0.3, 0.1, seed=0, optimizer="cg", train_centres=True)


def test_errors_are_clear(tmp_path, data):
    X, Y, _, _ = data
    with pytest.raises(RuntimeError, match="before init"):
        RBFNetwork(4, 0.3, 0.1, 0).predict(X)
    with pytest.raises(ValueError, match="cannot place"):
        RBFNetwork(50, 0.3, 0.1, 0).init(X[:10], Y[:10])
    with pytest.raises(ValueError, match="width"):
        RBFNetwork(4, 0.0, 0.1, 0)
    net = RBFNetwork(40, 0.3, 50.0, seed=0).init(X, Y)
    with pytest.raises(FloatingPointError, match="diverged"):
        for _ in range(50):
            net.train_epoch(X, Y)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="bad.npz"):
        RBFNetwork.load(bad)
