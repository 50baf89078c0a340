import math
from dataclasses import dataclass, field

import pytest

from devlearn.learning.lcas import (
    STAGES,
    Constraint,
    ConstraintKind,
    LCASScheduler,
    Saturation,
    Stage,
    StageHistory,
)
from devlearn.recording.telemetry import MemorySink


def test_table3_order_names_and_abilities():
    names = ["visual_resolution", "eye_joint", "shoulder_elbow", "wrist_gripper", "wheel"]
    assert [c.name for c in STAGES] == names
    assert [c.ability for c in STAGES] == ["fixation", "saccade", "hand_eye", "near_body_grasping",
                                           "mobile_grasping"]
    assert {k.value for k in ConstraintKind} == {"hardware", "sensory_motor", "cognitive", "maturational",
                                                 "environmental"}
    assert STAGES[2].locks == ("shoulder", "elbow", "tactile") and STAGES[4].locks == ("m1", "m2")
    assert STAGES[3].locks == ("wrist", "gripper")  # touch comes with the toy in the hand (docs/learner.md)


@pytest.mark.parametrize(
    "g_prev, g_now, expected",
    [
        (0.015, 0.010, True),  # small change, below phi
        (0.010, 0.030, False),  # G above phi
        (0.60, 0.010, False),  # change of 0.59 is not below eps = 0.5
        (0.75, 0.25, False),  # change exactly eps = 0.5: the inequality is strict (and G > phi)
        (0.51, 0.015, True),  # change 0.495 < eps and G < phi
        (0.52, 0.015, False),  # change 0.505 >= eps
        (0.02, 0.0199, True),
        (0.0199, 0.02, False),  # G == phi is not below phi
    ],
)
def test_eq1_truth_table(g_prev, g_now, expected):
    sat = Saturation(psi=10, eps=0.5, phi=0.02)
    for i in range(1, 11):
        assert sat.update(i, g_prev) is False  # epoch 10 has no G(0) to look back to
    results = [sat.update(i, g_now if i == 20 else g_prev) for i in range(11, 21)]
    assert results[:-1] == [False] * 9  # only multiples of psi are evaluated
    assert results[-1] is expected


def test_eq1_only_at_multiples_of_psi_and_never_before_a_lookback():
    sat = Saturation(psi=5, eps=0.5, phi=0.02)
    out = [sat.update(i, 0.001) for i in range(1, 16)]
    # Epoch 5 has no G(0) to compare with; 10 and 15 do.
    assert out == [False] * 9 + [True] + [False] * 4 + [True]
    with pytest.raises(ValueError):
        sat.update(0, 0.1)
    with pytest.raises(ValueError):
        sat.update(16, math.nan)
    with pytest.raises(ValueError):
        Saturation(psi=0)


def test_eps_controls_the_change_term():
    sat = Saturation(psi=2, eps=0.001, phi=1.0)
    assert [sat.update(i, g) for i, g in enumerate([0.9, 0.5, 0.4, 0.3], 1)] == [False, False, False, False]
    assert [sat.update(i, g) for i, g in enumerate([0.3, 0.3], 5)] == [False, True]


@dataclass
class ExpDecayStage:
    """A fake learner whose G decays geometrically towards a floor."""

    constraint: Constraint
    g0: float = 1.0
    rate: float = 0.7
    floor: float = 0.0
    calls: list = field(default_factory=list)

    def run_epoch(self, i: int) -> float:
        self.calls.append(i)
        return self.floor + self.g0 * self.rate**i


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1.5
        return self.t


def test_scheduler_lifts_in_order_and_stops_at_saturation():
    stages = [ExpDecayStage(c) for c in STAGES]
    assert all(isinstance(s, Stage) for s in stages)
    sink = MemorySink()
    done = []
    sched = LCASScheduler(stages, lambda s: Saturation(10, 0.5, 0.02), max_epochs=200, sink=sink,
                          on_stage_done=lambda k, s, h: done.append((k, s.constraint.name, h.epochs)),
                          wall_clock=FakeClock())
    hist = sched.run()
    # 0.7**i < 0.02 first at i = 11, so the first multiple of 10 where Sat holds is 20.
    assert [h.epochs for h in hist] == [20] * 5 and all(h.saturated for h in hist)
    assert all(s.calls == list(range(1, 21)) for s in stages)
    assert [d[1] for d in done] == [c.name for c in STAGES] and [d[0] for d in done] == [0, 1, 2, 3, 4]
    assert hist[0].G[0] == pytest.approx(0.7) and hist[0].final_G == pytest.approx(0.7**20)
    assert hist[0].wall_s == pytest.approx(1.5)
    ev = sink.events()
    assert ev[0].startswith("constraint visual_resolution lifted")
    assert ev[1].startswith("stage visual_resolution saturated at epoch 20, G=")
    assert [e.split()[1] for e in ev if e.startswith("constraint")] == [c.name for c in STAGES]
    assert len(sink.scalars("lcas/wheel/G")) == 20


def test_stage_that_never_saturates_stops_at_max_epochs():
    stages = [ExpDecayStage(STAGES[0]), ExpDecayStage(STAGES[1], floor=0.05), ExpDecayStage(STAGES[2])]
    sink = MemorySink()
    hist = LCASScheduler(stages, lambda s: Saturation(), {"visual_resolution": 50, "eye_joint": 37,
                                                          "shoulder_elbow": 15}, sink).run()
    assert [(h.epochs, h.saturated) for h in hist] == [(20, True), (37, False), (15, False)]
    assert "stage eye_joint stopped at max_epochs=37 without saturating" in sink.events()[3]
    assert [r.args[1] for r in sink.of("event")][3] == "WARN"


@dataclass
class LiftedOnly:
    constraint: Constraint
    skipped: str = "lifted together with the next"
    lifted: int = 0

    def lift(self) -> None:
        self.lifted += 1

    def run_epoch(self, i: int) -> float:
        raise AssertionError("no epochs")


def test_a_skipped_stage_is_lifted_and_recorded_without_epochs():
    skip = LiftedOnly(STAGES[2])
    stages = [ExpDecayStage(STAGES[1]), skip, ExpDecayStage(STAGES[3])]
    sink = MemorySink()
    done = []
    hist = LCASScheduler(stages, lambda s: Saturation(), 100, sink,
                         on_stage_done=lambda k, s, h: done.append(k)).run()
    assert skip.lifted == 1 and done == [0, 1, 2]
    assert (hist[1].epochs, hist[1].saturated, hist[1].G, hist[1].final_G) == (0, False, [], None)
    assert hist[2].saturated and stages[2].calls == list(range(1, 21))
    assert "constraint shoulder_elbow lifted: lifted together with the next" in sink.events()


def test_resume_from_stage_k():
    stages = [ExpDecayStage(c) for c in STAGES[:3]]
    first = LCASScheduler(stages, lambda s: Saturation(), 100).run()
    fresh = [ExpDecayStage(c) for c in STAGES[:3]]
    previous = [StageHistory.from_dict(h.as_dict()) for h in first[:2]]
    hist = LCASScheduler(fresh, lambda s: Saturation(), 100).run(start=2, previous=previous)
    assert fresh[0].calls == [] and fresh[1].calls == [] and fresh[2].calls == list(range(1, 21))
    assert [h.name for h in hist] == ["visual_resolution", "eye_joint", "shoulder_elbow"]
    with pytest.raises(ValueError, match="earlier histories"):
        LCASScheduler(fresh, lambda s: Saturation(), 100).run(start=2, previous=previous[:1])


def test_per_stage_saturation_and_bad_config():
    stages = [ExpDecayStage(STAGES[0]), ExpDecayStage(STAGES[1])]
    psi = {"visual_resolution": 3, "eye_joint": 25}
    hist = LCASScheduler(stages, lambda s: Saturation(psi[s.constraint.name]), 100).run()
    # psi=25: epoch 25 has no G(0) to compare with, so the first chance is epoch 50.
    assert [h.epochs for h in hist] == [12, 50]
    # A factory without arguments works too (Saturation itself: the paper's defaults).
    hist = LCASScheduler([ExpDecayStage(STAGES[0])], Saturation, 100).run()
    assert hist[0].epochs == 20 and hist[0].saturated
    with pytest.raises(ValueError, match="no entry for stage 'eye_joint'"):
        LCASScheduler(stages, lambda s: Saturation(), {"visual_resolution": 5}).run()
    with pytest.raises(ValueError, match="distinct"):
        LCASScheduler([stages[0], stages[0]], lambda s: Saturation(), 5)
