"""LCAS, "Lift-Constraint, Act, Saturate" (Wu et al. 2017, Algorithm 1 and Equation 1).

Constraints are lifted one at a time in the order of the paper's Table 3. Under each constraint
the learner runs epochs (Act) and reports the stage's global excitation ``G(i)``; the stage ends
when ``Sat(i)`` (Saturate) turns true or after ``max_epochs``, and the next constraint is lifted.
"""

from __future__ import annotations

import enum
import inspect
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from devlearn.errors import LearningError
from devlearn.recording.telemetry import NullSink, Sink


class Saturation:
    """``Sat(i)`` of Equation 1.

    True only when ``i`` is a positive multiple of ``psi`` and both ``|G(i) - G(i - psi)| < eps``
    and ``G(i) < phi``; false at every other epoch. There is no ``G(0)`` (nothing has been learned
    before epoch 1), so the first epoch that can saturate is ``2 psi``. Feed every epoch's ``G`` through
    :meth:`update` (epochs counted from 1 within the stage); it remembers what it needs.
    """

    def __init__(self, psi: int = 10, eps: float = 0.5, phi: float = 0.02) -> None:
        if psi < 1:
            raise ValueError(f"saturation psi must be a positive number of epochs, got {psi}")
        if not (eps > 0 and phi > 0):
            raise ValueError(f"saturation eps and phi must be positive, got eps={eps}, phi={phi}")
        self.psi, self.eps, self.phi = int(psi), float(eps), float(phi)
        self._history: dict[int, float] = {}

    def update(self, i: int, G: float) -> bool:
        """Record ``G(i)`` and return ``Sat(i)``."""
        if i < 1:
            raise ValueError(f"saturation epochs count from 1, got {i}")
        if not math.isfinite(G):
            raise ValueError(f"global excitation G({i}) is not finite: {G}")
        self._history[i] = float(G)
        # Keep only what a later evaluation can look back to.
        for old in [k for k in self._history if k < i - self.psi]:
            del self._history[old]
        if i % self.psi:
            return False
        previous = self._history.get(i - self.psi)
        if previous is None:
            return False
        return abs(G - previous) < self.eps and G < self.phi


class ConstraintKind(enum.Enum):
    """The constraint types of the paper's Table 2."""

    HARDWARE = "hardware"  # eye joint, arm joint, wheel motor
    SENSORY_MOTOR = "sensory_motor"  # tactile sensor, arm movement range
    COGNITIVE = "cognitive"  # neural network
    MATURATIONAL = "maturational"  # network convergence threshold
    ENVIRONMENTAL = "environmental"  # location of the target object


@dataclass(frozen=True)
class Constraint:
    """One developmental constraint: what it locks until lifted and the ability lifting it develops."""

    name: str
    kind: ConstraintKind
    ability: str
    # What the constraint layer holds while this constraint is in force: joint and wheel names,
    # "resolution" (images at a lowered resolution), "tactile" (touch cannot be read).
    locks: tuple[str, ...]
    description: str = ""


# Table 3, in lift order (a contract: the stages run in this order). ``locks`` is the one place that
# says what each constraint holds; devlearn.learning.constraints enforces it. Touch comes with the toy in the
# hand (hand-eye), not with near-body grasping as in the paper: hand-eye must feel whether the toy is
# still held, or a dropped toy's place on the floor would be paired with the arm's joints.
STAGES: tuple[Constraint, ...] = (
    Constraint("visual_resolution", ConstraintKind.SENSORY_MOTOR, "fixation", ("resolution",),
               "eyes see a low-resolution image, raised level by level"),
    Constraint("eye_joint", ConstraintKind.HARDWARE, "saccade", ("pan", "tilt"),
               "eye joints locked until fixation is learned"),
    Constraint("shoulder_elbow", ConstraintKind.HARDWARE, "hand_eye", ("shoulder", "elbow", "tactile"),
               "shoulder, elbow and touch locked; lifting them starts motor babbling for R1"),
    Constraint("wrist_gripper", ConstraintKind.SENSORY_MOTOR, "near_body_grasping", ("wrist", "gripper"),
               "wrist and gripper locked during hand-eye learning"),
    Constraint("wheel", ConstraintKind.HARDWARE, "mobile_grasping", ("m1", "m2"),
               "wheels disabled until the simple game saturates; R2 is learned after"),
)


@runtime_checkable
class Stage(Protocol):
    """A learning stage under one constraint.

    ``run_epoch(i)`` does one epoch of learning (``i`` from 1) and returns ``G(i)``. A stage may
    also offer ``state_dict()`` / ``load_state_dict(d)`` for checkpoints (optional, not checked).
    A stage with a true ``skipped`` (the reason) has no epochs: the scheduler calls its ``lift()``
    and records it unsaturated with no ``G``.
    """

    constraint: Constraint

    def run_epoch(self, i: int) -> float: ...


@dataclass
class StageHistory:
    """What happened in one stage: ``G`` per epoch (index 0 is epoch 1)."""

    name: str
    ability: str
    G: list[float] = field(default_factory=list)  # noqa: N815 - the paper's symbol
    epochs: int = 0
    saturated: bool = False
    wall_s: float = 0.0

    @property
    def final_G(self) -> float | None:  # noqa: N802
        return self.G[-1] if self.G else None

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "ability": self.ability, "G": list(self.G), "epochs": self.epochs,
                "saturated": self.saturated, "wall_s": self.wall_s, "final_G": self.final_G}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StageHistory:
        return cls(d["name"], d["ability"], list(d["G"]), int(d["epochs"]), bool(d["saturated"]),
                   float(d["wall_s"]))


class LCASScheduler:
    """Algorithm 1: lift each constraint in turn, act until ``Sat(i)`` or ``max_epochs``.

    ``stages`` are :class:`Stage` objects in Table 3 order; ``saturation_factory(stage)`` (or a
    factory taking no argument) returns a fresh :class:`Saturation` for each stage, so stages may
    use different ``psi/eps/phi``;
    ``max_epochs`` is an int or a per-stage-name dict. ``on_stage_done(k, stage, history)`` runs
    after stage ``k`` (0-based) finishes, which is where callers checkpoint. ``run(start=k)``
    resumes at stage ``k``, taking the earlier stages' histories from ``previous``.
    ``wall_clock`` is injectable for tests; it only measures, it never waits.
    """

    def __init__(
        self,
        stages: Sequence[Stage],
        saturation_factory: Callable[[Stage], Saturation] | Callable[[], Saturation],
        max_epochs: int | dict[str, int],
        sink: Sink | None = None,
        on_stage_done: Callable[[int, Stage, StageHistory], None] | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        names = [s.constraint.name for s in stages]
        if len(set(names)) != len(names):
            raise ValueError(f"LCAS stages must have distinct constraint names, got {names}")
        self.stages = list(stages)
        self.saturation_factory = saturation_factory
        self._factory_takes_stage = _takes_argument(saturation_factory)
        self.max_epochs = max_epochs
        self.sink = sink if sink is not None else NullSink()
        self.on_stage_done = on_stage_done
        self.wall_clock = wall_clock
        self.history: list[StageHistory] = []

    def _limit(self, stage: Stage) -> int:
        if isinstance(self.max_epochs, dict):
            limit = self.max_epochs.get(stage.constraint.name)
            if limit is None:
                raise ValueError(f"LCAS max_epochs has no entry for stage {stage.constraint.name!r}")
        else:
            limit = self.max_epochs
        if limit < 1:
            raise ValueError(f"LCAS max_epochs for {stage.constraint.name!r} must be >= 1, got {limit}")
        return int(limit)

    def run_stage(self, k: int) -> StageHistory:
        """Lift constraint ``k`` and act under it until saturated or out of epochs."""
        stage = self.stages[k]
        c = stage.constraint
        hist = StageHistory(c.name, c.ability)
        done = sum(h.epochs for h in self.history)  # the epoch timeline runs on across stages
        self.sink.set_epoch(done + 1)
        skipped = getattr(stage, "skipped", None)
        if skipped:  # lifted now, learned in the next stage (the direct curriculum's hand-eye)
            stage.lift()
            self.sink.log_event(f"constraint {c.name} lifted: {skipped}")
            return hist
        sat = self.saturation_factory(stage) if self._factory_takes_stage else self.saturation_factory()
        limit = self._limit(stage)
        self.sink.log_event(f"constraint {c.name} lifted: learning {c.ability} (up to {limit} epochs)")
        t0 = self.wall_clock()
        for i in range(1, limit + 1):
            self.sink.set_epoch(done + i)
            g = float(stage.run_epoch(i))
            if not math.isfinite(g):
                raise LearningError(f"{c.name}: G is {g} at epoch {i}: the stage's network diverged "
                                    "(lower its learning_rate, or extend a shipped profile)")
            hist.G.append(g)
            hist.epochs = i
            self.sink.log_scalar(f"lcas/{c.name}/G", g)
            if sat.update(i, g):
                hist.saturated = True
                break
        hist.wall_s = self.wall_clock() - t0
        if hist.saturated:
            self.sink.log_event(f"stage {c.name} saturated at epoch {hist.epochs}, G={hist.final_G:.4g}")
        else:
            self.sink.log_event(
                f"stage {c.name} stopped at max_epochs={limit} without saturating, G={hist.final_G:.4g}",
                level="WARN",
            )
        return hist

    def run(self, start: int = 0, previous: Sequence[StageHistory] = ()) -> list[StageHistory]:
        """Run stages ``start..end``; returns the history of every stage (earlier ones from ``previous``)."""
        if not 0 <= start <= len(self.stages):
            raise ValueError(f"LCAS start stage {start} outside 0..{len(self.stages)}")
        if len(previous) < start:
            raise ValueError(f"LCAS resume at stage {start} needs the {start} earlier histories")
        self.history = list(previous[:start])
        if start:
            self.sink.log_event(f"resuming at stage {start} ({self.stages[start - 1].constraint.name} done)"
                                if start < len(self.stages) else "all stages already done")
        for k in range(start, len(self.stages)):
            hist = self.run_stage(k)
            self.history.append(hist)
            if self.on_stage_done is not None:
                self.on_stage_done(k, self.stages[k], hist)
        return self.history


def _takes_argument(fn: Callable) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):  # builtins without a signature: assume the documented form
        return True
    # The stage is passed only to a required positional parameter (so ``Saturation`` itself, whose
    # parameters all have defaults, is called without one).
    return any(p.kind == p.VAR_POSITIONAL
               or (p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty)
               for p in params)
