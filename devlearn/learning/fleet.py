"""One learner, many bodies (``devlearn --robots N``): the run's own robot and N - 1 more, each in a
Ray actor of its own, play the collecting stages' tries and the evaluation's trials in rounds.

The learner stays one: the pools, the networks, LCAS and every decision live in the driver. At a
stage's start each body gets what its tries need of the learner (the saccade model, the lifted
constraints, the pools; for a game, R1 and R2); in every round each body plays one try, the driver's
own robot first, and the results are merged in robot order, so the same seed and N give the same
samples whichever actor finishes first. Each body keeps its own seed stream (its world's and its
babbling's) and what it learns or adapts of its own world (the toy's colour, the drive-shift model),
as separate bodies would. Stages 1-2 are played by the driver's robot alone (docs/learner.md says why).

The bodies run on a Ray of the run's own on this machine (loopback), or on a cluster the user names
with ``--address``; nodes share no filesystem, so a body whose node lacks the robot TOML builds its
robot from the resolved description the run saved.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from devlearn.errors import LearningError, UsageError

MOBILE = "mobile"
GAME = "game:"  # the fleet name of an evaluation game: game:simple, game:complex
HERE = object()  # a try still to be played by this process's own robot


def tries_in_rounds(stage, full):
    """``(robot, result)`` for a stage's (or an evaluation game's) tries until ``full()``, each try
    begun on the learner's sink (``begin_try``) before it is played, so that what the driver's robot
    sees during a try is recorded with it. One robot: ``(None, HERE)``, which the caller then plays
    itself (``stage.attempt()``). A fleet (``--robots N``): rounds of one try per body, the driver's
    robot's (0) played here while the others play theirs, then robots 1..N-1 in order, each result
    as its body returned it; a round that fills the pool (or plays the last trial) leaves the rest out."""
    fleet, sink = stage.learner.fleet, stage.learner.sink
    if fleet is not None:
        fleet.begin_stage(stage)
    while not full():
        if fleet is None:
            sink.begin_try()
            yield None, HERE
            continue
        playing = fleet.start_round(stage)
        sink.begin_try()
        own = stage.attempt()
        others = fleet.finish_round(playing)  # every body's answer before any is used: a failure stops the round whole
        yield 0, own
        for k, result in enumerate(others, start=1):
            if full():
                break
            sink.begin_try()
            yield k, result


def body_seed(seed: int, k: int) -> int:
    """Robot ``k``'s seed (k >= 1; robot 0 is the run's own, seeded with the run's seed)."""
    return int(np.random.SeedSequence([seed, k]).generate_state(1)[0])


@dataclass(frozen=True)
class Bodies:
    """What a fleet's bodies are made from: the run's backend, robot and profile, and where they run."""

    robots: int
    backend: str
    robot_config: Path | None  # the robot TOML on the driver's machine (None: the backend's default)
    robot: dict  # its content, resolved (a run's config.json "robot")
    seed: int  # the run's (robot 0's); body k's is body_seed(seed, k)
    learner: dict  # the profile as plain data
    curriculum: str
    address: str | None = None  # a Ray cluster's HOST:PORT (None: a Ray of the run's own, loopback)


def body_robot(robot: dict, config: Path | None, k: int) -> dict:
    """Robot ``k``'s description: the run's, with an emulator's files (its final state, its servos'
    EEPROM) of its own, ``NAME-robotK.json`` beside the run's: one emulator per robot."""
    emulator = robot.get("emulator")
    if not isinstance(emulator, dict) or not any(emulator.get(key) for key in ("final_state", "eeprom")):
        return robot
    folder = config.parent if config else Path.cwd()
    own = dict(emulator)
    for key in ("final_state", "eeprom"):
        if emulator.get(key):
            path = Path(emulator[key]) if Path(emulator[key]).is_absolute() else folder / emulator[key]
            own[key] = str(path.with_name(f"{path.stem}-robot{k}{path.suffix}"))
    return {**robot, "emulator": own}


def robot_config_here(path: str | None, robot: dict) -> Path | None:
    """The robot TOML to build a body from on this node: the driver's file where this node has it
    unchanged, else the resolved description written to a file of the body's own."""
    from robot_hal import configfile

    if path is None or (Path(path).is_file() and configfile.read_robot_toml(path) == robot):
        return Path(path) if path else None
    from devlearn.experiments.task import profile_toml

    fd, name = tempfile.mkstemp(prefix="devlearn-body-", suffix=".toml")
    with os.fdopen(fd, "w") as f:
        f.write(profile_toml(robot))
    return Path(name)


class BodyWorker:
    """One extra robot of a fleet and the learner's replica that plays its tries (the Ray actor)."""

    def __init__(self, bodies: Bodies, k: int):
        from devlearn.learning.learner import Learner
        from devlearn.learning.skills import learn_toy_appearance
        from devlearn.learning.stages import build_stages
        from devlearn.recording.telemetry import NullSink
        from devlearn.runs.profile import LearnerConfig
        from robot_hal import configfile, create_robot

        cfg = configfile.build(LearnerConfig, bodies.learner, source="fleet", key="learner")
        seed = body_seed(bodies.seed, k)
        robot = body_robot(bodies.robot, bodies.robot_config, k)
        config = robot_config_here(str(bodies.robot_config) if bodies.robot_config else None, robot)
        self.own_config = config if config != bodies.robot_config else None  # written here: removed at close
        self.robot = create_robot(bodies.backend, config, seed=seed)
        self.robot.__enter__()
        self.learner = Learner(self.robot, cfg, NullSink(), seed)
        # Each body's toy has a colour of its own (its world's seed): it learns it as robot 0 did.
        learn_toy_appearance(self.learner)
        self.stages = {s.fleet_name: s for s in build_stages(self.learner, bodies.curriculum)
                       if hasattr(s, "attempt")}
        self.stage = None

    def begin(self, name: str, state: dict, pools: dict, networks: dict) -> None:
        """Take the learner's state (not its seed stream nor its toy's colour: the body keeps its own),
        pools and networks, and prepare the stage (or the game ``game:NAME``) on this body, as the
        driver's robot did."""
        from devlearn.learning.evaluation import Game
        from devlearn.learning.learner import SamplePool
        from devlearn.learning.rbf import RBFNetwork

        learner = self.learner
        learner.load_state_dict({k: v for k, v in state.items() if k not in ("rng", "appearance")})
        learner.pools = {n: SamplePool.from_state_dict(pools[n]) if n in pools else SamplePool()
                         for n in learner.pools}
        for net, arrays in networks.items():
            setattr(learner, net, RBFNetwork.from_state_dict(arrays))
        if name.startswith(GAME):
            self.stage = Game(learner, name[len(GAME):])
            return
        self.stage = self.stages[name]
        self.stage.prepare()
        if name != MOBILE:
            self.stage.grip_toy()

    def attempt(self, new_inputs: list[np.ndarray], new_outputs: list[np.ndarray]):
        """The samples the driver merged since the last round, then one try of this body."""
        pool = self.learner.pools.get(self.stage.fleet_name)
        for x, y in zip(new_inputs, new_outputs, strict=True):
            pool.add(x, y)
        return self.stage.attempt()

    def snapshot(self) -> dict:
        """What is this body's own, for a checkpoint: its world, its seed stream, its toy's colour."""
        return {"world": self.robot.world_state(), "rng": self.learner.rng.bit_generator.state,
                "appearance": self.learner.eyes.appearance.state_dict()}

    def restore(self, snap: dict) -> None:
        from devlearn.perception.appearance import ToyAppearance

        self.robot.restart_world(snap["world"])
        self.learner.rng.bit_generator.state = snap["rng"]
        self.learner.eyes.set_appearance(ToyAppearance.from_state_dict(snap["appearance"]))

    def counters(self) -> dict:
        return self.robot.counters.as_dict()

    def node(self) -> str:
        """The Ray node this body runs on."""
        import ray

        return ray.get_runtime_context().get_node_id()

    def close(self) -> None:
        try:
            self.robot.__exit__(None, None, None)
        finally:
            if self.own_config is not None:
                self.own_config.unlink(missing_ok=True)


class FleetError(LearningError):
    """A body of the fleet failed: the run stops, naming it (its last checkpoint is kept)."""


class Fleet:
    """The driver's side: the bodies 1..N-1 as Ray actors, on a Ray of the run's own (loopback) or
    on the cluster at ``bodies.address``."""

    def __init__(self, bodies: Bodies):
        from devlearn.experiments.engine import import_ray, init_local_ray, join_cluster

        self.ray = import_ray()
        self.temp_dir = None
        if bodies.address:
            join_cluster(self.ray, bodies.address)
        else:
            self.temp_dir = init_local_ray(self.ray, bodies.robots, nice=0)
        actor = self.ray.remote(num_cpus=1, max_restarts=0)(BodyWorker)
        self.actors = [actor.remote(bodies, k) for k in range(1, bodies.robots)]
        self.sent = 0
        self.nodes = len(set(self._get([a.node.remote() for a in self.actors])))  # every body is up

    @property
    def size(self) -> int:
        return 1 + len(self.actors)

    def _get(self, refs: list) -> list:
        """Each body's answer, in robot order; a body that failed stops the run, named."""
        out = []
        for k, ref in enumerate(refs, start=1):
            try:
                out.append(self.ray.get(ref))
            except self.ray.exceptions.RayError as e:
                lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
                why = lines[-1].split(". ")[0].rstrip(".") if lines else ""  # Ray's first sentence: what
                raise FleetError(f"fleet: robot {k} of {self.size} failed ({type(e).__name__}: {why}); the run "
                                 "stops at its last checkpoint") from None
        return out

    def begin_stage(self, stage) -> None:
        """Every body takes the learner's state, pools and (for a game) networks, and prepares."""
        learner = stage.learner
        pools = {n: p.state_dict() for n, p in learner.pools.items() if len(p)}
        networks = ({n: getattr(learner, n).state_dict() for n in ("r1", "r2") if getattr(learner, n).initialised}
                    if stage.fleet_name.startswith(GAME) else {})
        self._get([a.begin.remote(stage.fleet_name, learner.state_dict(), pools, networks) for a in self.actors])
        pool = learner.pools.get(stage.fleet_name)
        self.sent = len(pool) if pool is not None else 0

    def start_round(self, stage) -> list:
        """Robots 1..N-1 begin one try each, with the samples the driver merged since their last."""
        pool = stage.learner.pools.get(stage.fleet_name)
        new = (pool.inputs[self.sent:], pool.outputs[self.sent:]) if pool is not None else ([], [])
        self.sent = len(pool) if pool is not None else 0
        return [a.attempt.remote(*new) for a in self.actors]

    def finish_round(self, playing: list) -> list:
        """Their results, in robot order."""
        return self._get(playing)

    def snapshots(self) -> list[dict]:
        return self._get([a.snapshot.remote() for a in self.actors])

    def restore(self, snaps: list[dict]) -> None:
        if len(snaps) != len(self.actors):
            raise UsageError(f"fleet: the checkpoint holds {len(snaps) + 1} robots, this run has {self.size}")
        self._get([a.restore.remote(s) for a, s in zip(self.actors, snaps, strict=True)])

    def counters(self) -> list[dict]:
        return self._get([a.counters.remote() for a in self.actors])

    def close(self) -> None:
        """Every body stopped (torque off, wheels stopped: its robot's own exit), then Ray."""
        try:
            self.ray.get([a.close.remote() for a in self.actors], timeout=30)
        except Exception:  # noqa: BLE001 - a body already gone has nothing left to stop
            pass
        try:
            self.ray.shutdown()
        finally:
            if self.temp_dir:
                shutil.rmtree(self.temp_dir, ignore_errors=True)


@contextmanager
def fleet_of(bodies: Bodies):
    """The other bodies of ``--robots N`` while the block runs (None for one robot: no Ray starts);
    on every way out each body stops (its robot's exit: torque off, wheels stopped) and Ray ends
    (or, on a cluster, the run leaves it)."""
    if bodies.robots == 1:
        yield None
        return
    fleet = Fleet(bodies)
    try:
        yield fleet
    finally:
        fleet.close()


def check_robots(robots: int, backend: str, address: str | None = None) -> None:
    if address is not None and robots == 1:
        raise UsageError(f"--address {address}: only with --robots N > 1 (one robot needs no Ray)")
    if robots < 1:
        raise UsageError(f"--robots {robots}: need at least 1")
    if robots > 1 and backend == "serial":
        raise UsageError(f"--robots {robots}: a physical fleet is out of scope (each real body needs its own "
                         "learned maps); --robots N > 1 runs on --backend sim or emulated")
    if address is None and robots > (os.cpu_count() or 1) * 8:
        raise UsageError(f"--robots {robots}: more than 8 robots per CPU of this machine")

