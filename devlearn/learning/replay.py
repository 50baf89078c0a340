"""Collect once, learn many times: a finished run's learning replayed from its saved pools, no robot.

What the robot collected does not depend on how R1 and R2 learn (R1's fit steers neither the
babbling nor the near-body pool, R2's none of the walks), so stages 3-5 (hand-eye, near-body with the
LCAS release, mobile) and Fig. 9's direct baseline can be trained again on the run's pools, with its
own profile (the same figures, digit for digit) or with other learner keys. Stages 1-2 and the
evaluation need the robot: a replay keeps the run's own stages 1-2 and has no evaluation.
"""

from __future__ import annotations

import time

from devlearn import numerics
from devlearn.errors import UsageError
from devlearn.learning.curriculum import direct_comparison, network_report, stage_report, stage_result
from devlearn.learning.lcas import LCASScheduler, Saturation
from devlearn.learning.learner import Learner, SamplePool, make_network
from devlearn.learning.stages import HandEyeStage, LiftedWithNext, MobileStage, NearBodyStage
from devlearn.recording.telemetry import NullSink
from devlearn.runs.profile import LearnerConfig
from devlearn.runs.provenance import provenance

# Keys a replay may change: how the networks learn and when LCAS lifts, and fewer training samples
# (the first of the run's own). Every other key changes what the robot would have collected.
LEARNING_PREFIXES = ("r1.", "r2.", "lcas.")
TRAINING_SIZES = {"hand_eye.train_samples": "hand_eye", "near_body.train_samples": "near_body",
                  "mobile.train_walks": "mobile"}
POOLS = ("hand_eye", "near_body", "mobile")


def check_settings(dotted: dict, saved: LearnerConfig, where: str = "--set ") -> None:
    """Refuse (UsageError) a key a replay cannot honour, naming it after ``where``."""
    for key, value in dotted.items():
        if key.startswith(LEARNING_PREFIXES):
            continue
        if key in TRAINING_SIZES:
            recorded = getattr(getattr(saved, TRAINING_SIZES[key]), key.split(".")[1])
            if not isinstance(value, int) or isinstance(value, bool) or value > recorded:
                raise UsageError(f"{where}{key}={value}: a replay learns from at most the run's own {recorded} "
                                 "training samples")
            continue
        raise UsageError(f"{where}{key}: changes what the robot collects, which a replay cannot; it may set "
                         f"{', '.join(p + '*' for p in LEARNING_PREFIXES)} and {', '.join(TRAINING_SIZES)}")


class PoolLearner(Learner):
    """A learner without a body: the run's pools and fresh networks, seeded as the run seeded them."""

    def __init__(self, cfg: LearnerConfig, seed: int, pools: dict[str, SamplePool]):
        self.cfg, self.seed, self.sink = cfg, seed, NullSink()
        self.r1 = make_network(cfg.r1, seed)
        self.r2 = make_network(cfg.r2, seed + 1)
        self.pools = pools


class _FromPool:
    """A stage whose pool is already collected: nothing to prepare, nothing to collect."""

    def prepare(self) -> None:
        return

    def collect(self) -> None:
        return


class _HandEye(_FromPool, HandEyeStage):
    pass


class _NearBody(_FromPool, NearBodyStage):
    pass


class _Mobile(_FromPool, MobileStage):
    pass


class _Skipped(LiftedWithNext):
    def lift(self) -> None:
        return


def replay(cfg: LearnerConfig, seed: int, curriculum: str, pools: dict[str, SamplePool], original: dict) -> dict:
    """The report of the run's learning replayed under ``cfg``: stages 3-5, networks, Fig. 9's
    comparison; stages 1-2 as the run had them; no evaluation."""
    for name in POOLS:
        if not len(pools.get(name, SamplePool())) and not (curriculum == "direct" and name == "hand_eye"):
            raise UsageError(f"replay: the run saved no {name} pool (did it finish?)")
    t0, cpu0 = time.monotonic(), time.process_time()
    learner = PoolLearner(cfg, seed, pools)
    reach = _Skipped(learner) if curriculum == "direct" else _HandEye(learner)
    stages = [reach, _NearBody(learner), _Mobile(learner)]
    results: list[dict] = []
    lc = cfg.lcas
    LCASScheduler(stages, lambda s: Saturation(lc.psi, lc.eps, lc.phi), lc.max_epochs,
                  on_stage_done=lambda k, stage, hist: results.append(stage_result(stage, hist))).run()
    recorded = {s["constraint"]: s for s in original["stages"]}
    replayed = [stage_report(r) for r in results]
    for st in replayed:  # the tries are the run's own: the robot made them
        st.update({k: recorded[st["constraint"]][k] for k in ("tries", "outcomes") if k in recorded[st["constraint"]]})
    return {"devlearn": provenance(), "numerics": numerics.state(), "replay_of": original.get("devlearn"),
            "backend": original.get("backend"), "profile": cfg.profile, "curriculum": curriculum, "seed": seed,
            "wall_s": time.monotonic() - t0, "cpu_s": time.process_time() - cpu0,
            "stages": list(original["stages"][:2]) + replayed,
            "networks": network_report(learner), "comparison": direct_comparison(learner, results, curriculum),
            "evaluation": None}
