"""Three disjoint sets per network: LCAS decides on the validation set; the test set only reports."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from devlearn.learning.lcas import Saturation
from devlearn.learning.learner import Learner, SamplePool, make_network
from devlearn.learning.stages import NearBodyStage
from devlearn.recording.telemetry import NullSink
from devlearn.runs.profile import BabbleConfig, RbfConfig


def pool_of(n: int, seed: int = 0) -> SamplePool:
    rng = np.random.default_rng(seed)
    pool = SamplePool()
    for x in rng.uniform(0, 1, (n, 3)):
        pool.add(x, np.array([np.sin(3 * x[0]), x[1] * x[2], np.cos(2 * x[2]), 0.5 * x[0]]))
    return pool


def test_the_three_sets_are_disjoint_and_an_old_pool_keeps_its_held_out_set_as_test():
    pool = pool_of(50)
    s = pool.split(10, 15, rng_seed=3)
    assert (len(s.X), len(s.X_val), len(s.X_test)) == (25, 10, 15)
    rows = [tuple(r) for part in (s.X, s.X_val, s.X_test) for r in part]
    assert len(set(rows)) == 50  # every sample in exactly one set
    # A run saved before validation sets held out one set, which its report called the test set.
    assert np.array_equal(pool.split(0, 15, rng_seed=3).X_test, s.X_test)


def near_body_stage(pool: SamplePool) -> NearBodyStage:
    cfg = SimpleNamespace(near_body=BabbleConfig(train_samples=30, validation_samples=10, test_samples=10),
                          r1=RbfConfig(centres=8, width=0.3))
    learner = SimpleNamespace(cfg=cfg, seed=0, pools={"near_body": pool}, sink=NullSink(),
                              r1=make_network(cfg.r1, seed=0))
    learner.reach_split = lambda name: Learner.reach_split(learner, name)
    stage = NearBodyStage(learner)
    stage.prepare = stage.collect = lambda: None  # the pool is full already: no robot needed
    return stage


def run_lcas(stage: NearBodyStage, epochs: int = 80) -> tuple[list[float], int | None]:
    sat, G = Saturation(psi=10, eps=0.5, phi=0.2), []
    for i in range(1, epochs + 1):
        G.append(stage.run_epoch(i))
        if sat.update(i, G[-1]):
            return G, i
    return G, None


def test_lcas_never_reads_the_test_set():
    clean = near_body_stage(pool_of(50))
    G, saturated_at = run_lcas(clean)
    poisoned_pool = pool_of(50)
    test_rows = {tuple(r) for r in poisoned_pool.split(10, 10, rng_seed=0).X_test}
    for k, x in enumerate(poisoned_pool.inputs):
        if tuple(x) in test_rows:
            poisoned_pool.outputs[k] = np.full(4, 9.0)  # test targets nobody could fit
    poisoned = near_body_stage(poisoned_pool)
    G2, saturated_at2 = run_lcas(poisoned)
    assert saturated_at is not None and (G2, saturated_at2) == (G, saturated_at)
    # The test set was read, for the report only: its curve is what changed.
    assert clean.train_error == poisoned.train_error
    assert min(poisoned.test_error) > 5 > max(clean.test_error)
