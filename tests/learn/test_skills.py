"""The put-down and release reflexes of devlearn.skills on a scripted arm: what they command and when
they stop, independent of any physics."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from devlearn import skills
from devlearn.config import GraspConfig
from devlearn.perception import Fixation
from robot_hal import JointSpec, TactileReading

SPECS = {
    "shoulder": JointSpec("shoulder", -0.8, 0.8, 1.0, 2.0, 0.0),
    "elbow": JointSpec("elbow", -0.8, 0.2, 1.0, 2.0, -0.4),
    "wrist": JointSpec("wrist", -0.5, 2.3, 1.0, 2.0, 0.3),
    "gripper": JointSpec("gripper", 0.0, 1.0, 1.0, 2.0, 1.0),
}


class ScriptedArm:
    """Moves instantly; touch force follows a script indexed by the wrist steps taken."""

    def __init__(self, q: dict[str, float], forces: list[float]):
        self.specs = SPECS
        self.q = dict(q)
        self.forces = forces
        self.steps = 0
        self.moves: list[dict[str, float]] = []

    def read(self) -> dict[str, float]:
        return dict(self.q)

    def move(self, targets, timeout=5.0):
        self.moves.append(dict(targets))
        if "wrist" in targets and set(targets) == {"wrist"}:
            self.steps += 1
        self.q.update(targets)

    def tactile(self) -> TactileReading:
        return TactileReading(True, self.forces[min(self.steps, len(self.forces) - 1)], 0.0)


def learner(arm: ScriptedArm, **grasp) -> SimpleNamespace:
    cfg = SimpleNamespace(grasp=GraspConfig(**grasp))
    return SimpleNamespace(body=SimpleNamespace(arm=arm), robot=SimpleNamespace(arm=arm), cfg=cfg,
                           clock=SimpleNamespace(sleep=lambda s: None))


def test_lower_to_floor_ignores_a_creeping_force_and_stops_at_the_step_rise():
    # The grip force creeps up 3 % a step as the hand turns down (in all 15 % over the resting
    # level), then jumps when the toy meets the floor at the sixth step.
    forces = [10.0, 10.3, 10.6, 10.9, 11.2, 11.5, 14.0, 14.5]
    arm = ScriptedArm({"shoulder": 0.0, "elbow": 0.0, "wrist": 0.3, "gripper": 0.55}, forces)
    assert skills.lower_to_floor(learner(arm), limit=1.9)
    assert arm.steps == 6
    assert arm.q["wrist"] == pytest.approx(0.3 + 6 * 0.04)


def test_lower_to_floor_gives_up_at_the_limit_without_a_rise():
    arm = ScriptedArm({"shoulder": 0.0, "elbow": 0.0, "wrist": 0.3, "gripper": 0.55}, [10.0])
    assert not skills.lower_to_floor(learner(arm), limit=0.5)
    assert arm.q["wrist"] == pytest.approx(0.5)


def test_release_loosens_first_then_lifts_keeping_the_hand_pitch():
    put = {"shoulder": -0.3, "elbow": 0.05, "wrist": 1.0, "gripper": 0.55}
    arm = ScriptedArm(put, [10.0])
    skills.release(learner(arm, loosen=0.06, retreat=0.3), put)
    assert arm.moves[0] == {"gripper": pytest.approx(0.61)}
    assert arm.moves[1] == {"gripper": 1.0}
    lift = arm.moves[2]
    assert lift["elbow"] == pytest.approx(put["elbow"] - 0.3) and lift["wrist"] == pytest.approx(put["wrist"] + 0.3)
    assert arm.q["shoulder"] == SPECS["shoulder"].upper  # parked on the side away from the toy (right)


def test_release_near_the_wrist_limit_lifts_by_what_the_wrist_can_fold():
    put = {"shoulder": 0.2, "elbow": -0.1, "wrist": 2.2, "gripper": 0.55}
    arm = ScriptedArm(put, [10.0])
    skills.release(learner(arm, retreat=0.3), put)
    lift = arm.moves[2]
    assert lift["wrist"] == pytest.approx(2.3) and lift["elbow"] == pytest.approx(-0.2)


@pytest.mark.parametrize(("pan", "parked"), [(0.3, "lower"), (-0.3, "upper")])
def test_clear_view_parks_the_arm_on_the_side_away_from_the_toy(pan, parked):
    arm = ScriptedArm({"shoulder": 0.0, "elbow": -0.4, "wrist": 0.3, "gripper": 1.0}, [0.0])
    again = Fixation(True, np.array([pan, -0.6, 0.1]), 0.2, 1)
    L = learner(arm)
    L.eyes = SimpleNamespace(fixate=lambda: again)
    assert skills.clear_view(L, Fixation(True, np.array([pan, -0.6, 0.1]), 0.2, 1)) is again
    assert arm.q["shoulder"] == getattr(SPECS["shoulder"], parked)
