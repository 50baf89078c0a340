"""What a learner run costs the simulator, counted rather than timed: physics steps, simulated time
and renders, per near-body try, per walk, and per skill inside them.

Run: python -m benchmarks.sim_cost OUT.json [devlearn options...]   (e.g. --profile quick --seed 0)

It plays the run in this process with ``World.step`` and the renderer wrapped, and attributes each
physics step to the stage try and the skill on the call stack when it was taken. Works on any
commit whose backends/sim has ``World.step`` and ``cameras._render`` (it is run with PYTHONPATH set
to an old checkout by bench_speed.py), so it only reads names, never imports new ones.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

# Frames that name a try (the outer unit) and a skill (where inside it); innermost skill wins.
TRIES = {"sample": "near_body", "random_walk_sample": "walk"}
SKILLS = ("lower_to_floor", "release", "park_arm", "grasp_at", "find_toy", "fixate", "turn", "grip_toy",
          "place_in_gripper", "approach", "clear_view", "play_round", "drive", "settle")


# The HAL call doing the stepping; a bare clock.sleep from the learner is a settle wait.
MECHANISMS = ("_move", "drive", "place_in_gripper")


def _where() -> tuple[str, str, str]:
    """(try kind, skill, mechanism) of the present call stack."""
    frame = sys._getframe(2)
    skill, kind, how = "", "other", ""
    while frame is not None:
        name = frame.f_code.co_name
        if not how and name in MECHANISMS:
            how = name.strip("_")
        if not skill and name in SKILLS:
            skill = name
        if name in TRIES:
            owner = frame.f_locals.get("self")
            if name == "random_walk_sample" or type(owner).__name__ == "NearBodyStage":
                kind = TRIES[name]
                break
            if type(owner).__name__ == "HandEyeStage":
                kind = "hand_eye"
                break
        if name == "play_round":
            kind = "evaluation"
            break
        frame = frame.f_back
    return kind, skill or "-", how or "sleep"


class Counts:
    def __init__(self) -> None:
        self.steps: Counter = Counter()
        self.renders: Counter = Counter()
        self.tries: Counter = Counter()
        self.last_time = 0.0
        self.shoves: list[tuple[float, float]] = []  # per near-body try: chassis (m, rad)
        self.shove_by_skill: defaultdict = defaultdict(lambda: np.zeros(2))

    def install(self) -> None:
        from backends.sim import cameras, world
        from devlearn.learning import skills, stages

        counts = self
        # Every physics step of this code goes through World._step; older code had only World.step.
        stepper = "_step" if hasattr(world.World, "_step") else "step"
        step = getattr(world.World, stepper)

        def counted_step(self, n: int = 1) -> None:
            counts.last_time = self.time
            touching = any(c[2] in self.toys for c in world.p.getContactPoints(bodyA=self.robot,
                                                                                physicsClientId=self.client))
            where = _where()
            counts.steps[(*where, "contact" if touching else "free")] += n
            before = self.base_pose()
            step(self, n)
            after = self.base_pose()
            # Where the chassis is shoved: its travel (m) and turn (rad), by skill.
            counts.shove_by_skill[where[:2]] += np.array(
                (math.hypot(after[0] - before[0], after[1] - before[1]),
                 abs(math.remainder(after[2] - before[2], math.tau))))

        setattr(world.World, stepper, counted_step)
        render = cameras._render

        def counted_render(*args, **kwargs):
            counts.renders[_where()] += 1
            return render(*args, **kwargs)

        cameras._render = counted_render
        sample = stages.NearBodyStage.sample

        def counted_sample(self):
            counts.tries["near_body"] += 1
            learner = getattr(self, "learner", None) or self.L  # "L" before 444fad6
            robot = learner.robot if hasattr(learner, "robot") else learner.body.unwrapped
            world = robot.world
            before = world.base_pose()
            try:
                return sample(self)
            finally:
                # How far the try shoved the chassis (it should stand still while the arm plays).
                after = world.base_pose()
                counts.shoves.append((math.hypot(after[0] - before[0], after[1] - before[1]),
                                      abs(math.remainder(after[2] - before[2], math.tau))))

        stages.NearBodyStage.sample = counted_sample
        walk = skills.random_walk_sample

        def counted_walk(learner):
            counts.tries["walk"] += 1
            return walk(learner)

        skills.random_walk_sample = counted_walk
        stages.random_walk_sample = counted_walk

    def summary(self) -> dict:
        by_kind: Counter = Counter()
        renders_by_kind: Counter = Counter()
        contact: Counter = Counter()
        for (kind, _, _, touch), n in self.steps.items():
            by_kind[kind] += n
            contact[f"{kind}/{touch}"] += n
        for (kind, *_), n in self.renders.items():
            renders_by_kind[kind] += n
        out = {"steps": dict(by_kind), "renders": dict(renders_by_kind), "tries": dict(self.tries),
               "contact": dict(contact),
               "steps_by_skill": {"/".join(k): n for k, n in sorted(self.steps.items())},
               "chassis_path_by_skill": {"/".join(k): [round(float(x), 5) for x in v]
                                         for k, v in sorted(self.shove_by_skill.items())},
               "renders_by_skill": {"/".join(k): n for k, n in sorted(self.renders.items())}}
        if self.shoves:
            shove = np.array(self.shoves)
            out["chassis_per_near_body"] = {"median_m": float(np.median(shove[:, 0])),
                                            "max_m": float(shove[:, 0].max()),
                                            "median_rad": float(np.median(shove[:, 1])),
                                            "max_rad": float(shove[:, 1].max())}
        for kind in ("near_body", "walk"):
            if self.tries[kind]:
                out[f"steps_per_{kind}"] = by_kind[kind] / self.tries[kind]
                out[f"renders_per_{kind}"] = renders_by_kind[kind] / self.tries[kind]
        return out


def _sim_time(counts: Counts) -> float:
    """Simulated seconds of the run's last robot (read from the world the probe saw stepping)."""
    return counts.last_time


def main(argv: list[str]) -> int:
    out, args = Path(argv[0]), argv[1:]
    sys.path.insert(0, str(Path.cwd()))
    counts = Counts()
    counts.install()
    from devlearn.app.cli import main as devlearn

    start = time.perf_counter()
    code = devlearn(args)
    summary = counts.summary() | {"wall_s": time.perf_counter() - start, "exit": code,
                                  "sim_s": _sim_time(counts)}
    out.write_text(json.dumps(summary, indent=1))
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
