"""What the learning robot carries from stage to stage: its constrained body, its eyes, the
networks R1 and R2, the sample pools and the normalisations of its visual and joint spaces."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from devlearn.learning.constraints import ConstrainedRobot
from devlearn.learning.drive_shift import DriveShiftModel
from devlearn.learning.rbf import RBFNetwork
from devlearn.perception.appearance import ToyAppearance
from devlearn.perception.look import Eyes, SaccadeModel
from devlearn.perception.tracking import TrackStats
from devlearn.perception.vision import VisualSpace
from devlearn.recording.telemetry import Sink
from devlearn.runs.profile import LearnerConfig, RbfConfig
from robot_hal import ARM_JOINTS, JointSpec, Robot


class Split(NamedTuple):
    X: np.ndarray
    Y: np.ndarray
    X_val: np.ndarray
    Y_val: np.ndarray
    X_test: np.ndarray
    Y_test: np.ndarray


@dataclass
class SamplePool:
    """Samples e = (input, output) as the robot collects them, split at random into three disjoint
    sets: training, validation (the stage's G) and test (the reported error, never a decision)."""

    inputs: list[np.ndarray] = field(default_factory=list)
    outputs: list[np.ndarray] = field(default_factory=list)

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        self.inputs.append(np.asarray(x, dtype=float))
        self.outputs.append(np.asarray(y, dtype=float))

    def __len__(self) -> int:
        return len(self.inputs)

    def split(self, n_validation: int, n_test: int, rng_seed: int, n_train: int | None = None) -> Split:
        """The pool in a random order: the first ``n_test`` samples test, the next ``n_validation``
        validation, the rest training (the first ``n_train`` of them: a replay learning from fewer).
        A pool saved before validation sets existed gives, with ``n_validation=0``, the held-out set
        its run reported."""
        X, Y = np.array(self.inputs), np.array(self.outputs)
        order = np.random.default_rng(rng_seed).permutation(len(X))
        test, val = order[:n_test], order[n_test:n_test + n_validation]
        train = order[n_test + n_validation:][:n_train]
        return Split(X[train], Y[train], X[val], Y[val], X[test], Y[test])

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"inputs": np.array(self.inputs), "outputs": np.array(self.outputs)}

    @classmethod
    def load(cls, path: Path) -> SamplePool:
        """A pool a run saved (``pools/NAME.npz``)."""
        with np.load(path) as z:
            return cls.from_state_dict({k: z[k] for k in z.files})

    @classmethod
    def from_state_dict(cls, state: dict[str, np.ndarray]) -> SamplePool:
        X, Y = np.asarray(state["inputs"], dtype=float), np.asarray(state["outputs"], dtype=float)
        if X.ndim != 2 or Y.ndim != 2 or len(X) != len(Y):
            raise ValueError(f"a sample pool needs inputs and outputs of one row per sample, got {X.shape} "
                             f"and {Y.shape}")
        return cls(list(X), list(Y))


class JointSpace:
    """Arm joint values scaled to [0, 1] by their ranges: the paper's error scale."""

    def __init__(self, specs: dict[str, JointSpec]):
        self.specs = [specs[n] for n in ARM_JOINTS]

    def normalise(self, q: dict[str, float]) -> np.ndarray:
        return np.array([s.normalise(q[s.name]) for s in self.specs])

    def denormalise(self, unit: np.ndarray) -> dict[str, float]:
        unit = np.clip(unit, 0.0, 1.0)
        return {s.name: float(s.denormalise(u)) for s, u in zip(self.specs, unit, strict=True)}


def make_network(cfg: RbfConfig, seed: int) -> RBFNetwork:
    return RBFNetwork(cfg.centres, cfg.width, cfg.learning_rate, seed, cfg.momentum,
                      optimizer=cfg.optimizer, lr_scale=cfg.lr_scale)


class Learner:
    def __init__(self, robot: Robot, cfg: LearnerConfig, sink: Sink, seed: int):
        self.cfg = cfg
        self.sink = sink
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        # The learner's only way to its robot: everything it senses and does passes the constraints.
        self.body = ConstrainedRobot(robot, cfg.fixation.levels[0])
        self.saccade_model = SaccadeModel(cfg.saccade.prior)
        self.drive_shift = DriveShiftModel()
        native = robot.head.camera_model.left
        self.eyes = Eyes(self.body.head, native.fx, cfg.vision, cfg.saccade, cfg.tracking, sink, self.saccade_model)
        v = cfg.vision
        self.visual = VisualSpace(v.pan_range, v.tilt_range, v.disparity_range)
        self.joints = JointSpace(robot.arm.specs)
        self.r1 = make_network(cfg.r1, seed)
        self.r2 = make_network(cfg.r2, seed + 1)
        self.pools: dict[str, SamplePool] = {"hand_eye": SamplePool(), "near_body": SamplePool(),
                                             "mobile": SamplePool()}
        # Normalised visual positions of toys the robot has found within reach (from its own walks).
        self.reach_goal: np.ndarray | None = None
        self.grasps: list[dict] = []
        # The other bodies of ``--robots N`` (devlearn.learning.fleet.Fleet), None for one robot.
        self.fleet = None

    # R2's encoding: PA lies in [-1, 1]^3 (differences of unit-cube positions), MA within
    # +-motor_span (D steps of the largest wheel increment a random walk takes).
    @property
    def motor_span(self) -> float:
        m = self.cfg.mobile
        return m.max_steps * (m.step_forward[1] + m.step_turn)

    @staticmethod
    def encode_walk(PA: np.ndarray) -> np.ndarray:
        return (np.asarray(PA) + 1.0) / 2.0

    def encode_motor(self, MA: np.ndarray) -> np.ndarray:
        return (np.asarray(MA) + self.motor_span) / (2 * self.motor_span)

    def decode_motor(self, y: np.ndarray) -> np.ndarray:
        return np.asarray(y) * 2 * self.motor_span - self.motor_span

    def reach_split(self, pool: str) -> Split:
        """A reach pool (hand_eye, near_body) split as its stage trains on it."""
        c = getattr(self.cfg, pool)
        return self.pools[pool].split(c.validation_samples, c.test_samples, self.seed, c.train_samples)

    def encoded_walks(self) -> Split:
        """The mobile pool split as stage 5 trains on it, encoded for R2 (inputs walks, outputs motor)."""
        c = self.cfg.mobile
        s = self.pools["mobile"].split(c.validation_walks, c.test_walks, self.seed, c.train_walks)
        return Split(*(self.encode_motor(a) if i % 2 else self.encode_walk(a) for i, a in enumerate(s)))

    @property
    def clock(self):
        return self.body.clock

    def mark_time(self, step: int = 0) -> None:
        """Stamp the telemetry with the clock and log the joint state (and so the robot model's pose)."""
        self.sink.set_time(self.clock.now(), step)
        head, arm = self.body.head.read(), self.body.arm.read()
        self.sink.log_joints("head", head)
        self.sink.log_joints("arm", arm)
        self.sink.log_robot_pose(head | arm)
        self.sink.log_odometry(self.body.base.odometry().positions)

    def state_dict(self) -> dict:
        """JSON-able learner state (networks and pools are saved as arrays beside it)."""
        return {"lifted": list(self.body.lifted), "saccade": self.saccade_model.state_dict(),
                "drive_shift": self.drive_shift.state_dict(),
                "look_std_rad": self.eyes.measurement_rad, "tracking": self.eyes.stats.as_dict(),
                "appearance": None if self.eyes.appearance is None else self.eyes.appearance.state_dict(),
                "reach_goal": None if self.reach_goal is None else self.reach_goal.tolist(),
                "grasps": self.grasps, "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        for name in state["lifted"]:
            self.body.lift(name)
        self.saccade_model.load_state_dict(state["saccade"])
        if "drive_shift" in state:  # older checkpoints lack it: the model learns again on the next walks
            self.drive_shift.load_state_dict(state["drive_shift"])
        self.reach_goal = None if state["reach_goal"] is None else np.asarray(state["reach_goal"])
        self.grasps = list(state["grasps"])
        if "look_std_rad" in state:  # older checkpoints lack the tracker's state
            self.eyes.measurement_rad = float(state["look_std_rad"])
            self.eyes.stats = TrackStats(**state["tracking"])
        if state.get("appearance") is not None:  # older checkpoints lack it: the toy is shown again
            self.eyes.set_appearance(ToyAppearance.from_state_dict(state["appearance"]))
        if "rng" in state:  # checkpoints of older versions lack it (a resume then draws anew)
            self.rng.bit_generator.state = state["rng"]
