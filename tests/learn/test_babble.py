"""Babbling steered toward where the near-body pool is thin."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from devlearn.learning.learner import JointSpace, SamplePool
from devlearn.learning.stages import NearBodyStage
from devlearn.runs.profile import BabbleConfig
from robot_hal import JointSpec

SPECS = {"shoulder": JointSpec("shoulder", -0.8, 0.8, 1.0, 2.0, 0.0),
         "elbow": JointSpec("elbow", -0.8, 0.2, 1.0, 2.0, -0.4),
         "wrist": JointSpec("wrist", -0.5, 2.3, 1.0, 2.0, 0.3),
         "gripper": JointSpec("gripper", 0.0, 1.0, 1.0, 2.0, 1.0)}
RANGES = {"shoulder": (-0.75, 0.75), "elbow": (-0.16, 0.1), "wrist": (0.3, 1.9)}


def stage(candidates: int, seed: int = 0) -> NearBodyStage:
    cfg = SimpleNamespace(near_body=BabbleConfig(ranges=RANGES, candidates=candidates))
    learner = SimpleNamespace(cfg=cfg, rng=np.random.default_rng(seed), joints=JointSpace(SPECS),
                              pools={"near_body": SamplePool()})
    return NearBodyStage(learner)


def collect(s: NearBodyStage, n: int) -> np.ndarray:
    """Babble ``n`` poses, each becoming a sample at once (shoulder and elbow as babbled)."""
    for _ in range(n):
        q = s.babble()
        s.pool.add(np.zeros(3), s.learner.joints.normalise(q | {"wrist": 1.0, "gripper": 0.5}))
    return np.array(s.pool.outputs)[:, :2]


def largest_gap(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """How far the point of the babbling range worst served by the pool is from its nearest sample."""
    grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40)), -1).reshape(-1, 2)
    return float(np.max(np.min(np.linalg.norm(grid[:, None] - points[None], axis=2), axis=1)))


def test_one_candidate_is_plain_uniform_babbling():
    s = stage(1, seed=3)
    rng = np.random.default_rng(3)
    assert s.babble() == {j: rng.uniform(*RANGES[j]) for j in ("shoulder", "elbow", "wrist")}


def test_steered_babbling_leaves_smaller_holes_than_random():
    lo = np.array([SPECS["shoulder"].normalise(-0.75), SPECS["elbow"].normalise(-0.16)])
    hi = np.array([SPECS["shoulder"].normalise(0.75), SPECS["elbow"].normalise(0.1)])
    gaps = {c: np.mean([largest_gap(collect(stage(c, seed), 80), lo, hi) for seed in range(5)]) for c in (1, 8)}
    assert gaps[8] < 0.7 * gaps[1]
