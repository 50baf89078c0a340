"""The put-down and release reflexes of devlearn.learning.skills on a scripted arm: what they command and when
they stop, independent of any physics."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from devlearn.learning import skills
from devlearn.perception.look import Fixation
from devlearn.runs.profile import GraspConfig, TimingConfig
from robot_hal import JointSpec, TactileReading

SPECS = {
    "shoulder": JointSpec("shoulder", -0.8, 0.8, 1.0, 2.0, 0.0),
    "elbow": JointSpec("elbow", -0.8, 0.2, 1.0, 2.0, -0.4),
    "wrist": JointSpec("wrist", -0.5, 2.3, 1.0, 2.0, 0.3),
    "gripper": JointSpec("gripper", 0.0, 1.0, 1.0, 2.0, 1.0),
}


class ScriptedArm:
    """Moves instantly. A floor stops the wrist at ``floor_wrist`` when a move is compliant; a move at
    full torque would press on through it (what the compliant move exists to avoid)."""

    def __init__(self, q: dict[str, float], floor_wrist: float | None = None, holding: bool = True):
        self.specs = SPECS
        self.q = dict(q)
        self.floor_wrist = floor_wrist
        self.holding = holding
        self.moves: list[dict[str, float]] = []
        self.efforts: list[float | None] = []

    def read(self) -> dict[str, float]:
        return dict(self.q)

    def move(self, targets, timeout=5.0, effort=None):
        self.moves.append(dict(targets))
        self.efforts.append(effort)
        self.q.update(targets)
        reached = True
        if effort is not None and self.floor_wrist is not None and self.q["wrist"] > self.floor_wrist:
            self.q["wrist"], reached = self.floor_wrist, False
        return SimpleNamespace(reached=reached, positions=dict(self.q))

    def tactile(self) -> TactileReading:
        return TactileReading(self.holding, 10.0 if self.holding else 0.0, 0.0)


def learner(arm: ScriptedArm, **grasp) -> SimpleNamespace:
    cfg = SimpleNamespace(grasp=GraspConfig(**grasp), timing=TimingConfig())
    return SimpleNamespace(body=SimpleNamespace(arm=arm), cfg=cfg,
                           clock=SimpleNamespace(sleep=lambda s: None))


HELD = {"shoulder": 0.0, "elbow": 0.0, "wrist": 0.3, "gripper": 0.55}


def test_lower_to_floor_is_one_compliant_move_that_stops_on_the_floor():
    arm = ScriptedArm(HELD, floor_wrist=0.92)
    assert skills.lower_to_floor(learner(arm, floor_effort=0.1), limit=1.9)
    assert arm.moves == [{"wrist": 1.9}] and arm.efforts == [0.1]
    assert arm.q["wrist"] == pytest.approx(0.92)


def test_lower_to_floor_fails_at_the_limit_or_without_the_toy():
    assert not skills.lower_to_floor(learner(ScriptedArm(HELD, floor_wrist=None)), limit=1.9)
    assert not skills.lower_to_floor(learner(ScriptedArm(HELD, floor_wrist=0.9, holding=False)), limit=1.9)


def test_release_loosens_first_then_lifts_keeping_the_hand_pitch():
    put = {"shoulder": -0.3, "elbow": 0.05, "wrist": 1.0, "gripper": 0.55}
    arm = ScriptedArm(put)
    skills.release(learner(arm, loosen=0.06, retreat=0.3), put)
    assert arm.moves[0] == {"gripper": pytest.approx(0.61)}
    assert arm.moves[1] == {"gripper": 1.0}
    lift = arm.moves[2]
    assert lift["elbow"] == pytest.approx(put["elbow"] - 0.3) and lift["wrist"] == pytest.approx(put["wrist"] + 0.3)
    assert arm.q["shoulder"] == SPECS["shoulder"].upper  # parked on the side away from the toy (right)


def test_release_near_the_wrist_limit_lifts_by_what_the_wrist_can_fold():
    put = {"shoulder": 0.2, "elbow": -0.1, "wrist": 2.2, "gripper": 0.55}
    arm = ScriptedArm(put)
    skills.release(learner(arm, retreat=0.3), put)
    lift = arm.moves[2]
    assert lift["wrist"] == pytest.approx(2.3) and lift["elbow"] == pytest.approx(-0.2)


@pytest.mark.parametrize(("pan", "parked"), [(0.3, "lower"), (-0.3, "upper")])
def test_clear_view_parks_the_arm_on_the_side_away_from_the_toy(pan, parked):
    arm = ScriptedArm({"shoulder": 0.0, "elbow": -0.4, "wrist": 0.3, "gripper": 1.0})
    again = Fixation(True, np.array([pan, -0.6, 0.1]), 0.2, 1)
    robot_learner = learner(arm)
    robot_learner.eyes = SimpleNamespace(fixate=lambda: again)
    assert skills.clear_view(robot_learner, Fixation(True, np.array([pan, -0.6, 0.1]), 0.2, 1)) is again
    assert arm.q["shoulder"] == getattr(SPECS["shoulder"], parked)


class ScriptedEyes:
    """The toy is at ``toy`` (pan, tilt); a fixation succeeds when the head points within the view
    (0.4 rad) of it, and turns record where the head was sent."""

    def __init__(self, head: tuple[float, float], toy: tuple[float, float]):
        self.head, self.toy = np.array(head), np.array(toy)
        self.turns: list[tuple[float, float]] = []

    def fixate(self) -> Fixation:
        if np.abs(self.toy - self.head).max() > 0.4:
            return Fixation(False, None, float("inf"), 0)
        return Fixation(True, np.array([*self.toy, 0.1]), 0.5, 2)

    def turn(self, pan: float, tilt: float) -> None:
        self.turns.append((pan, tilt))
        self.head = np.array([pan, tilt])


def walker(eyes: ScriptedEyes, shift: tuple[float, float] | None) -> SimpleNamespace:
    """A learner whose drive-shift model (ready when ``shift`` is given) predicts that shift."""
    taught: list = []
    model = SimpleNamespace(ready=shift is not None, predict=lambda P, wheels: P[:2] + np.array(shift),
                            learn=lambda *a: taught.append(a))
    return SimpleNamespace(eyes=eyes, drive_shift=model, taught=taught)


BEFORE = Fixation(True, np.array([0.0, -0.5, 0.1]), 0.5, 2)


def test_refind_turns_where_the_drive_moved_the_toy_and_learns_from_it():
    eyes = ScriptedEyes(head=(0.0, -0.5), toy=(0.7, -0.6))  # the drive turned the toy out of view
    fix = skills.refind(walker(eyes, shift=(0.65, -0.1)), BEFORE, np.array([1.0, -1.0]))
    assert fix.ok and eyes.turns == [pytest.approx((0.65, -0.6))]


def test_refind_without_a_trained_model_gives_up_without_turning():
    eyes = ScriptedEyes(head=(0.0, -0.5), toy=(0.7, -0.6))
    learner = walker(eyes, shift=None)
    assert not skills.refind(learner, BEFORE, np.array([1.0, -1.0])).ok
    assert eyes.turns == [] and learner.taught == []


def test_refind_keeps_a_toy_still_in_view_and_learns_the_step():
    eyes = ScriptedEyes(head=(0.0, -0.5), toy=(0.1, -0.55))
    learner = walker(eyes, shift=(0.9, 0.0))
    assert skills.refind(learner, BEFORE, np.array([2.0, 2.0])).ok
    assert eyes.turns == [] and len(learner.taught) == 1


def scripted_round(monkeypatch, final_approaches: int, reach_after: int):
    """play_round with its skills scripted: the toy is in reach once ``reach_after`` approaches
    have been made; returns the attempt and how many approaches were made."""
    calls = {"approach": 0}
    seen = Fixation(True, np.array([0.0, -0.5, 0.1]), 0.5, 2)

    def approach(learner, fix):
        calls["approach"] += 1
        return fix, 2

    monkeypatch.setattr(skills, "find_toy", lambda learner: seen)
    monkeypatch.setattr(skills, "clear_view", lambda learner, fix: fix)
    monkeypatch.setattr(skills, "in_reach", lambda learner, P: calls["approach"] >= reach_after)
    grasp = lambda learner, P, game: skills.GraspAttempt(game, True, True, True, list(P), {})  # noqa: E731
    events: list[str] = []
    sink = SimpleNamespace(log_event=events.append, log_grasp=lambda attempt: None)
    learner = SimpleNamespace(cfg=SimpleNamespace(mobile=SimpleNamespace(final_approaches=final_approaches)),
                              visual=SimpleNamespace(normalise=lambda P: P), sink=sink, grasps=[])
    return skills.play_round(learner, "complex", grasp, approach), calls["approach"], events


def test_a_toy_just_outside_reach_once_the_view_is_clear_gets_one_more_approach(monkeypatch):
    attempt, approaches, events = scripted_round(monkeypatch, final_approaches=1, reach_after=2)
    assert attempt.success and approaches == 2 and attempt.approach_steps == 4
    assert len(events) == 1 and "final approach" in events[0]


def test_without_final_approaches_it_is_declined_as_out_of_reach(monkeypatch):
    attempt, approaches, _ = scripted_round(monkeypatch, final_approaches=0, reach_after=2)
    assert not attempt.success and attempt.reason == "toy not in reach" and approaches == 1
