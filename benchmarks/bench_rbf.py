"""RBF accuracy vs epochs on a smooth synthetic 3-D -> 4-D map (not a test; run as a script).

    python -m benchmarks.bench_rbf [--map smooth|wavy]

Prints, per setting, the held-out MAE after 100 and 500 epochs and the first epoch below 0.05,
for two seeds, and publishes the table to docs/results/rbf-<map>.md. 2,200 training and 512 test
samples, as in the paper's hand-eye experiment.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from benchmarks.results import publish, table
from devlearn.learning.rbf import RBFNetwork


def smooth_map(X: np.ndarray) -> np.ndarray:
    """A smooth, coupled map of [0,1]^3 into (0,1)^4, shaped like an inverse-kinematics table."""
    x, y, z = X.T
    return np.stack([
        0.5 + 0.4 * np.sin(2.0 * x - 1.0 + 0.5 * y),
        0.5 + 0.35 * np.cos(1.5 * y + 0.8 * z) * (0.6 + 0.4 * x),
        0.3 + 0.5 * x * z + 0.15 * np.sin(3 * y),
        0.5 + 0.3 * np.tanh(2 * (z - 0.5)) + 0.1 * x * y,
    ], 1)


def wavy_map(X: np.ndarray) -> np.ndarray:
    """The same shape with about twice the frequencies: six wide kernels can no longer represent it."""
    x, y, z = X.T
    return np.stack([
        0.5 + 0.4 * np.sin(4.5 * x - 1.0 + 1.2 * y),
        0.5 + 0.35 * np.cos(3.5 * y + 2.0 * z) * (0.6 + 0.4 * x),
        0.3 + 0.5 * x * z + 0.15 * np.sin(7 * y),
        0.5 + 0.3 * np.tanh(5 * (z - 0.5)) + 0.1 * np.sin(5 * x * y),
    ], 1)


MAPS = {"smooth": smooth_map, "wavy": wavy_map}

SETTINGS: list[tuple[str, dict, int | None]] = [
    ("paper: K=6 w=sqrt5, GD lr=0.1, full batch",
     dict(n_centres=6, width=math.sqrt(5), learning_rate=0.1), None),
    ("K=6 w=sqrt5, lipschitz lr=1 mom=0.95", dict(n_centres=6, width=math.sqrt(5), learning_rate=1.0,
                                                 momentum=0.95, lr_scale="lipschitz"), None),
    ("K=6 w=sqrt5, lipschitz lr=0.5 mom=0.9 mb=32", dict(n_centres=6, width=math.sqrt(5), learning_rate=0.5,
                                                        momentum=0.9, lr_scale="lipschitz"), 32),
    ("K=40 w=0.3, lipschitz lr=1 mom=0.9", dict(n_centres=40, width=0.3, learning_rate=1.0, momentum=0.9,
                                               lr_scale="lipschitz"), None),
    ("K=40 w=0.3, lipschitz lr=0.5 mom=0.9 mb=64", dict(n_centres=40, width=0.3, learning_rate=0.5,
                                                       momentum=0.9, lr_scale="lipschitz"), 64),
    ("K=40 w=0.3, adam lr=0.05", dict(n_centres=40, width=0.3, learning_rate=0.05, optimizer="adam"), None),
    ("K=40 w=0.15, conjugate gradient (default R1)", dict(n_centres=40, width=0.15, learning_rate=1.0,
                                                         optimizer="cg"), None),
    ("K=6 w=sqrt5, conjugate gradient", dict(n_centres=6, width=math.sqrt(5), learning_rate=1.0,
                                             optimizer="cg"), None),
    ("K=64 w=0.2, lipschitz lr=0.5 mb=64", dict(n_centres=64, width=0.2, learning_rate=0.5,
                                               lr_scale="lipschitz"), 64),
    ("K=100 w=0.15, lipschitz lr=1 mom=0.9", dict(n_centres=100, width=0.15, learning_rate=1.0, momentum=0.9,
                                                 lr_scale="lipschitz"), None),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", choices=sorted(MAPS), default="smooth")
    which = parser.parse_args().map
    f = MAPS[which]
    rng = np.random.default_rng(0)
    X, Xt = rng.random((2200, 3)), rng.random((512, 3))
    Y, Yt = f(X), f(Xt)
    constant = np.abs(Yt - Y.mean(0)).mean()
    print(f"constant-predictor test MAE {constant:.4f}")
    rows = []
    for name, kw, batch in SETTINGS:
        for seed in (0, 1):
            t0 = time.perf_counter()
            net = RBFNetwork(seed=seed, **kw).init(X, Y)
            at, first = {}, None
            for ep in range(1, 501):
                net.train_epoch(X, Y, batch)
                m = net.mae(Xt, Yt)
                if ep in (100, 500):
                    at[ep] = m
                if first is None and m < 0.05:
                    first = ep
            seconds = time.perf_counter() - t0
            print(f"{name:46s} seed {seed}: MAE@100 {at[100]:.4f}  MAE@500 {at[500]:.4f}  "
                  f"first<0.05 {first}  ({seconds:.1f} s)", flush=True)
            rows.append((name, seed, f"{at[100]:.4f}", f"{at[500]:.4f}", first or "-", f"{seconds:.1f}"))
    floors = []
    for k, w in [(6, math.sqrt(5)), (40, 0.3), (64, 0.2), (100, 0.15)]:
        net = RBFNetwork(k, w, 0.1, 0).init(X, Y, warm_start=True)
        floors.append((k, f"{w:.3g}", f"{net.mae(Xt, Yt):.4f}"))
        print(f"K={k} w={w:.3g} least-squares output layer (floor for these centres): MAE {floors[-1][2]}")
    body = "\n\n".join([
        f"{which} map, 2,200 training and 512 held-out samples; predicting the mean output gives {constant:.4f}.",
        table(("setting", "seed", "MAE @100", "MAE @500", "first epoch < 0.05", "wall s"), rows),
        "Least-squares output layer on the same centres (the floor training can reach):",
        table(("centres", "width", "MAE"), floors)])
    publish(f"rbf-{which}", f"RBF accuracy against epochs ({which} synthetic map)", body)


if __name__ == "__main__":
    main()
