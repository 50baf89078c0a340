"""One developmental run: the LCAS scheduler over the five stages, a checkpoint after each, the
Fig. 9 comparison, the evaluation games, and everything written to the run folder."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from devlearn import numerics
from devlearn.learning.evaluation import evaluate
from devlearn.learning.lcas import LCASScheduler, Saturation, StageHistory
from devlearn.learning.learner import Learner, SamplePool, make_network
from devlearn.learning.rbf import RBFNetwork
from devlearn.learning.skills import learn_toy_appearance
from devlearn.learning.stages import build_stages
from devlearn.recording.figures import write_figures
from devlearn.recording.telemetry import Sink
from devlearn.runs.checkpoint import CheckpointError, CheckpointStore, save_npz_atomic, write_json_atomic
from devlearn.runs.profile import LearnerConfig
from devlearn.runs.provenance import provenance
from robot_hal import Robot

# What a collecting stage says of its tries (how many; why the failed ones gave no sample).
TRY_KEYS = ("tries", "outcomes")
CURVE_KEYS = ("train_error", "test_error")  # per epoch, beside G (the validation error)


@dataclass
class RunSpec:
    """Everything that identifies a run; its fingerprint guards ``--resume``."""

    backend: str
    seed: int
    learner: dict  # the profile as plain data
    robot: dict  # the robot TOML as plain data
    curriculum: str = "developmental"  # or "direct": R1 learns without the hand-eye stage (Fig. 9)
    robots: int = 1  # bodies playing the tries (devlearn.learning.fleet); 1 is the paper's one robot

    def as_dict(self) -> dict:
        # One robot is not written, so a one-robot run's config and fingerprint are as they always were.
        return {"backend": self.backend, "seed": self.seed, "learner": self.learner, "robot": self.robot,
                "curriculum": self.curriculum, **({"robots": self.robots} if self.robots != 1 else {})}

    @classmethod
    def from_saved(cls, saved: dict) -> RunSpec:
        """From a run folder's config.json (folders of older versions have no curriculum key)."""
        return cls(saved["backend"], saved["seed"], saved["learner"], saved["robot"],
                   saved.get("curriculum", "developmental"), saved.get("robots", 1))


def add_counts(a: dict, b: dict) -> dict:
    """Counters summed key by key (nested tables too), e.g. the safety counters of two processes."""
    out = dict(a)
    for k, v in b.items():
        out[k] = add_counts(out.get(k, {}), v) if isinstance(v, dict) else out.get(k, 0) + v
    return out


class Curriculum:
    def __init__(self, robot: Robot, cfg: LearnerConfig, spec: RunSpec, run_dir: Path, sink: Sink, fingerprint: str):
        self.robot = robot
        self.cfg = cfg
        self.spec = spec
        self.run_dir = run_dir
        self.sink = sink
        self.fingerprint = fingerprint
        self.learner = Learner(robot, cfg, sink, spec.seed)
        self.stages = build_stages(self.learner, spec.curriculum)
        self.store = CheckpointStore(run_dir)
        self.results: list[dict] = []
        # Safety counters of the earlier processes of a resumed run (this process counts its own).
        self.earlier_counters: dict = {}
        # Set by restore(): the first stage still to run, and the world state to restart from.
        self.resume_at: int | None = None
        self._world: dict | None = None
        self._fleet_snapshots: list | None = None  # the other bodies' worlds, for attach()

    def attach(self, fleet) -> None:
        """The other bodies of ``--robots N`` (None: one robot), once they are up, restored to the
        checkpoint's worlds."""
        self.learner.fleet = fleet
        if fleet is not None and self._fleet_snapshots is not None:
            fleet.restore(self._fleet_snapshots)
            self._fleet_snapshots = None

    # -- checkpoints --------------------------------------------------------------------------------
    def _arrays(self) -> dict[str, dict[str, np.ndarray]]:
        learner = self.learner
        arrays = {f"pool_{name}": pool.state_dict() for name, pool in learner.pools.items() if len(pool)}
        for name, net in (("R1", learner.r1), ("R2", learner.r2)):
            if net.initialised:
                arrays[name] = net.state_dict()
        return arrays

    def _save(self, k: int, stage, hist: StageHistory) -> None:
        self.results.append(stage_result(stage, hist))
        world, fleet = self.robot.world_state(), self.learner.fleet
        bodies = fleet.snapshots() if fleet is not None else None
        extra = {**self.learner.state_dict(), "world": world, "counters": self.counters(),
                 **({"fleet": bodies} if bodies is not None else {})}
        self.store.save(k, self.fingerprint, self.results, self._arrays(), extra)
        self.sink.log_event(f"checkpoint written after stage {k + 1} ({hist.name})")
        # The next stage goes on from the saved world, here as in a process resuming from it, so a run
        # killed anywhere and resumed is the uninterrupted run.
        self.robot.restart_world(world)
        if fleet is not None:
            fleet.restore(bodies)

    def counters(self) -> dict:
        """The robot's safety counters (every body's, with a fleet) over every process of this run."""
        total = add_counts(self.earlier_counters, self.robot.counters.as_dict())
        for body in self.learner.fleet.counters() if self.learner.fleet is not None else []:
            total = add_counts(total, body)
        return total

    def restore(self, world: bool = True) -> int:
        """Load the checkpoint; returns the index of the first stage still to run. Works before the
        robot is connected (then the world restarts when ``run`` starts). ``world=False`` keeps the
        world as the robot's own seed made it (new games for ``evaluate``)."""
        ckpt = self.store.load(self.fingerprint)
        if ckpt.stage >= len(self.stages) or len(ckpt.results) != ckpt.stage + 1:
            raise CheckpointError(f"checkpoint in {self.run_dir}: stage {ckpt.stage} with {len(ckpt.results)} "
                                  f"results does not fit a curriculum of {len(self.stages)} stages")
        learner = self.learner
        try:
            learner.load_state_dict(ckpt.extra)
            for name, group in ckpt.arrays.items():
                if name.startswith("pool_") and name[5:] in learner.pools:
                    learner.pools[name[5:]] = SamplePool.from_state_dict(group)
                elif name == "R1":
                    learner.r1 = RBFNetwork.from_state_dict(group)
                elif name == "R2":
                    learner.r2 = RBFNetwork.from_state_dict(group)
                else:
                    raise ValueError(f"unknown array group {name!r}")
            for r in ckpt.results:
                StageHistory.from_dict(r)
            self.earlier_counters = dict(ckpt.extra.get("counters", {}))
            self._fleet_snapshots = ckpt.extra.get("fleet") if world else None  # new games: new worlds
            if world and "world" in ckpt.extra:
                # Checked (and applied) now; a robot not yet connected rebuilds its scene in run().
                self.robot.restart_world(ckpt.extra["world"])
                self._world = None if self.robot.state == "enabled" else ckpt.extra["world"]
        except (KeyError, ValueError, TypeError, IndexError, AttributeError) as e:
            raise CheckpointError(f"checkpoint in {self.run_dir}: not of the shape this version writes "
                                  f"({type(e).__name__}: {str(e)[:80]})") from None
        self.stages = build_stages(learner, self.spec.curriculum)
        self.results = list(ckpt.results)
        self.resume_at = ckpt.stage + 1
        return self.resume_at

    def _restart_world(self) -> None:
        """The checkpoint's world, once the robot is connected (restore() checked what it could before)."""
        if self._world is not None:
            try:
                self.robot.restart_world(self._world)
            except (KeyError, ValueError, TypeError, IndexError, AttributeError) as e:
                raise CheckpointError(f"checkpoint in {self.run_dir}: its world state is not of the shape this "
                                      f"version writes ({type(e).__name__}: {str(e)[:80]})") from None
            self._world = None

    # -- the run --------------------------------------------------------------------------------------
    def run(self, resume: bool = False, on_evaluation=None) -> dict:
        t0 = time.monotonic()
        # restore() may have run before the robot was connected (to check the checkpoint first).
        start = (self.restore() if self.resume_at is None else self.resume_at) if resume else 0
        self._restart_world()
        if not self.learner.eyes.knows_toy:
            learn_toy_appearance(self.learner)
        lc = self.cfg.lcas
        scheduler = LCASScheduler(self.stages, lambda s: Saturation(lc.psi, lc.eps, lc.phi), lc.max_epochs,
                                  self.sink, on_stage_done=self._save)
        previous = [StageHistory.from_dict(r) for r in self.results]
        scheduler.run(start=start, previous=previous)
        comparison = self.direct_comparison()
        ev = self.cfg.evaluation
        evaluation = evaluate(self.learner, ev.near_body_trials, ev.mobile_trials, on_evaluation)
        report = self.report(evaluation, comparison, time.monotonic() - t0, resumed_at=start if resume else None)
        self.write_outputs(report)
        return report

    def direct_comparison(self) -> dict:
        return direct_comparison(self.learner, self.results, self.spec.curriculum)

    def report(self, evaluation: dict, comparison: dict, wall_s: float, resumed_at: int | None) -> dict:
        learner = self.learner
        stages = [stage_report(r) for r in self.results]
        nets = network_report(learner)
        return {"devlearn": provenance(), "numerics": numerics.state(),
                "backend": self.spec.backend, "profile": self.cfg.profile, "curriculum": self.spec.curriculum,
                "seed": self.spec.seed, "wall_s": wall_s,
                # This process's CPU seconds (a resumed run's: since the resume): what a run costs,
                # where wall time also counts whatever else the machine ran.
                "cpu_s": time.process_time(),
                "resumed_at_stage": resumed_at, "stages": stages,
                "networks": nets, "comparison": comparison, "evaluation": evaluation,
                "safety": self.counters(),
                **({"fleet": {"robots": self.spec.robots}} if self.spec.robots != 1 else {}),
                # The fixation filter over the whole run (devlearn.perception.tracking), and one look's error.
                "tracking": {**learner.eyes.stats.as_dict(),
                             "look_std_px": learner.eyes.measurement_rad * learner.eyes.native_fx},
                # A backend may say more about its devices (the serial robot: bus retries, emulator, twin).
                **({"devices": self.robot.diagnostics()} if hasattr(self.robot, "diagnostics") else {})}

    def write_outputs(self, report: dict) -> None:
        learner = self.learner
        for name, net in (("R1", learner.r1), ("R2", learner.r2)):
            net.save(self.run_dir / "networks" / f"{name}.npz")
        for name, pool in learner.pools.items():
            if len(pool):
                save_npz_atomic(self.run_dir / "pools" / f"{name}.npz", **pool.state_dict())
        write_figures(report, self.run_dir / "figures")
        write_json_atomic(self.run_dir / "report.json", report)


def stage_result(stage, hist: StageHistory) -> dict:
    """What a finished stage leaves in the checkpoint: its history, samples, tries and curves."""
    result = hist.as_dict()
    result["samples"] = stage.samples
    result.update({key: getattr(stage, key) for key in TRY_KEYS + CURVE_KEYS if hasattr(stage, key)})
    return result


def stage_report(result: dict) -> dict:
    """One stage of report.json, from the result its checkpoint saved."""
    return {"constraint": result["name"], "ability": result["ability"], "saturated": result["saturated"],
            "epochs": result["epochs"], "samples": result["samples"], "G_final": result["final_G"],
            "wall_s": result["wall_s"], "G": result["G"],
            **{key: result[key] for key in TRY_KEYS + CURVE_KEYS if key in result}}


def network_report(learner: Learner) -> dict:
    """R1 and R2 on their test sets (per sample, for Fig. 10) and validation sets."""
    nets = {}
    for name, net, d in (("R1", learner.r1, learner.reach_split("near_body")),
                         ("R2", learner.r2, learner.encoded_walks())):
        per_sample = np.abs(net.predict(d.X_test) - d.Y_test).mean(axis=1)
        nets[name] = {"centres": net.n_centres, "width": net.width, "test_error": float(per_sample.mean()),
                      "test_samples": int(len(d.X_test)), "validation_error": net.mae(d.X_val, d.Y_val),
                      "validation_samples": int(len(d.X_val)), "per_sample_error": per_sample.tolist()}
    return nets


def direct_comparison(learner: Learner, results: list[dict], curriculum: str) -> dict:
    """Fig. 9: R1 trained directly on the all-joints pool for as many epochs as the developmental
    R1 had in stages 3 and 4 together, against the developmental curve. A direct run's own R1 is
    the direct curve; it has no developmental one (run the developmental curriculum beside it)."""
    by_name = {r["name"]: r for r in results}
    hand_eye, near = by_name["shoulder_elbow"]["G"], by_name["wrist_gripper"]["G"]
    if curriculum == "direct":
        return {"developmental": None, "direct": list(near), "lifted_at_epoch": 0}
    cfg, d = learner.cfg, learner.reach_split("near_body")
    direct = make_network(cfg.r1, learner.seed + 7)
    direct.init(d.X, n_out=4)
    curve, test_curve = [], []
    for _ in range(len(hand_eye) + len(near)):
        direct.train_epoch(d.X, d.Y, batch_size=cfg.r1.batch_size or None)
        curve.append(direct.mae(d.X_val, d.Y_val))
        test_curve.append(direct.mae(d.X_test, d.Y_test))
    # The curves are validation errors (the developmental one is its G); the direct network's test
    # errors beside them, to compare with the stages' own test_error.
    return {"developmental": list(hand_eye) + list(near), "direct": curve, "direct_test": test_curve,
            "lifted_at_epoch": len(hand_eye)}
