"""How many random walks the quick profile needs: R2's test error over random train/test splits of
walks pooled from several runs (the walks of every seed sample the same robot), for a few sizes.

Run: python -m benchmarks.walk_sizes RUN_DIR... [--splits 40]   (prints a table; not a test)
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from devlearn.learning.lcas import Saturation
from devlearn.learning.learner import make_network
from devlearn.runs.profile import load_profile


def walks(run_dirs: list[Path]) -> tuple[np.ndarray, np.ndarray]:
    X, Y = [], []
    for run in run_dirs:
        z = np.load(run / "pools" / "mobile.npz")
        X.append(z["inputs"])
        Y.append(z["outputs"])
    return np.concatenate(X), np.concatenate(Y)


def final_error(cfg, X, Y, train: int, test: int, rng: np.random.Generator, seed: int) -> float:
    """R2 trained on ``train`` walks until it saturates (or max_epochs), its error on ``test`` others."""
    span = cfg.mobile.max_steps * (cfg.mobile.step_forward[1] + cfg.mobile.step_turn)
    order = rng.permutation(len(X))
    tr, te = order[test:test + train], order[:test]
    enc_x, enc_y = (X + 1.0) / 2.0, (Y + span) / (2 * span)
    net = make_network(cfg.r2, seed)
    net.init(enc_x[tr], n_out=2)
    sat = Saturation(cfg.lcas.psi, cfg.lcas.eps, cfg.lcas.phi)
    g = net.mae(enc_x[te], enc_y[te])
    for i in range(1, cfg.lcas.max_epochs + 1):
        net.train_epoch(enc_x[tr], enc_y[tr], batch_size=cfg.r2.batch_size or None)
        g = net.mae(enc_x[te], enc_y[te])
        if sat.update(i, g):
            break
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--splits", type=int, default=40)
    parser.add_argument("--sizes", default="32+12,32+24,40+24,48+24")
    parser.add_argument("--centres", type=int, default=0, help="R2 centres (default: the profile's)")
    args = parser.parse_args()
    cfg = load_profile(args.profile)
    if args.centres:
        cfg = dataclasses.replace(cfg, r2=dataclasses.replace(cfg.r2, centres=args.centres))
    X, Y = walks(args.runs)
    print(f"{len(X)} walks from {len(args.runs)} runs; phi {cfg.lcas.phi}; R2 centres {cfg.r2.centres}")
    rng = np.random.default_rng(0)
    for size in args.sizes.split(","):
        train, test = map(int, size.split("+"))
        if train + test > len(X):
            continue
        g = np.array([final_error(cfg, X, Y, train, test, rng, s) for s in range(args.splits)])
        print(f"{size}: G mean {g.mean():.4f} sd {g.std():.4f} max {g.max():.4f}; "
              f"over phi {np.mean(g >= cfg.lcas.phi):.0%}")


if __name__ == "__main__":
    main()
