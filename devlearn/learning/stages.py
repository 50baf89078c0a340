"""The five stages of Table 3. Each runs epochs under its constraint and returns G(i), the stage's
global excitation, computed only from what the robot senses:

1. fixation (visual_resolution): uncertainty of the toy's retinal position, from the measured
   jitter of repeated looks, in image widths, averaged over the resolution levels (a level not yet
   reached counts as a whole image width). When a level's own uncertainty saturates the resolution rises to
   the next, so the constraint lifts level by level and the stage ends at native resolution.
2. saccade (eye_joint): retinal offset remaining after one predicted saccade, in half image widths.
3. hand-eye (shoulder_elbow): R1's mean absolute error on the validation slice of the babbling pool,
   in normalised joint space, wrist and gripper fixed.
4. near-body grasping (wrist_gripper): the same, on a re-collected pool with every arm joint free.
5. mobile grasping (wheel): R2's error on validation random walks, normalised by the motor range.

Stages 3-5 also record the training and test errors per epoch (``train_error``, ``test_error``), for
the figures; the test slice is never read by a decision.
"""

from __future__ import annotations

import numpy as np

from devlearn.errors import LearningError
from devlearn.learning.fleet import HERE, tries_in_rounds
from devlearn.learning.lcas import STAGES, Constraint, Saturation
from devlearn.learning.learner import Learner, SamplePool, Split
from devlearn.learning.skills import find_toy, grasp_at, lower_to_floor, random_walk_sample, release
from devlearn.recording.telemetry import counts_in_words
from robot_hal import ARM_JOINTS

CONSTRAINTS = {c.name: c for c in STAGES}


class FixationStage:
    constraint: Constraint = CONSTRAINTS["visual_resolution"]

    def __init__(self, learner: Learner):
        self.learner = learner
        self.level = 0
        self.saturation: Saturation | None = None
        self.looks: list[np.ndarray] = []
        self.total_looks = 0
        self.level_epoch = 0
        # Uncertainty reached at each level. A level not reached yet counts as a whole image width:
        # nothing is known there, so the stage cannot saturate before the native level.
        self.level_G = [1.0] * len(learner.cfg.fixation.levels)

    @property
    def samples(self) -> int:
        return self.total_looks

    def _start_level(self) -> None:
        learner = self.learner
        size = learner.cfg.fixation.levels[self.level]
        if self.level == len(learner.cfg.fixation.levels) - 1:
            learner.body.lift("visual_resolution")  # the last level is the native resolution
        else:
            learner.body.set_resolution(tuple(size))
        learner.body.playground.reset()
        learner.body.go_home()
        self._place_toy()
        self.looks = []
        self.level_epoch = 0
        lc = learner.cfg.lcas
        self.saturation = Saturation(lc.psi, lc.eps, lc.phi)
        learner.sink.log_event(f"fixation: resolution level {self.level + 1}/{len(learner.cfg.fixation.levels)} "
                         f"({size[0]}x{size[1]})")

    def _place_toy(self) -> None:
        """The caretaker puts a toy where the (still fixed) eyes see it."""
        learner = self.learner
        for _ in range(learner.cfg.timing.placement_tries):
            learner.body.playground.remove_toys()
            learner.body.playground.scatter(1, learner.body.playground.regions["reach"])
            learner.clock.sleep(learner.cfg.timing.toy_settle_s)
            if learner.eyes.look().both:
                return
        raise LearningError("fixation: no toy placement in the reach region is visible from the home pose")

    def jitter(self) -> np.ndarray:
        """Variance of one look's position (px^2 at this level: u and v of each eye), estimated from
        the looks so far, starting from an expected jitter weighted as ``prior_looks`` looks (a
        conjugate variance estimate)."""
        f = self.learner.cfg.fixation
        width = f.levels[self.level][0]
        z = np.array(self.looks).reshape(-1, 4)  # u_l, v_l, u_r, v_r per look
        n = len(z)
        spread = ((z - z.mean(axis=0)) ** 2).sum(axis=0) if n else np.zeros(4)
        return (f.prior_looks * (f.prior_jitter * width) ** 2 + spread) / (f.prior_looks + max(n - 1, 0))

    def G(self) -> float:  # noqa: N802
        """Posterior std of the retinal position (both eyes, u and v), in image widths: the jitter
        over the number of looks."""
        width = self.learner.cfg.fixation.levels[self.level][0]
        return float(np.sqrt((self.jitter() / max(len(self.looks), 1)).mean()) / width)

    def run_epoch(self, i: int) -> float:
        """One look. G(i) is the mean uncertainty over all resolution levels, so the stage can only
        saturate once the last level is learned; each level moves on when its own G saturates."""
        if self.saturation is None:
            self._start_level()
        look = self.learner.eyes.look()
        self.total_looks += 1
        self.level_epoch += 1
        if look.both:
            self.looks.append([look.left.u, look.left.v, look.right.u, look.right.v])
        self.level_G[self.level] = self.G()
        last = self.level == len(self.learner.cfg.fixation.levels) - 1
        if last:  # the tracker takes one look's error to be what native resolution shows
            self.learner.eyes.measurement_rad = float(np.sqrt(self.jitter().mean())) / self.learner.eyes.native_fx
        if self.saturation.update(self.level_epoch, self.level_G[self.level]) and not last:
            self.level += 1
            self._start_level()
        self.learner.mark_time(i)
        return float(np.mean(self.level_G))


class SaccadeStage:
    constraint: Constraint = CONSTRAINTS["eye_joint"]

    def __init__(self, learner: Learner):
        self.learner = learner
        self.ready = False

    @property
    def samples(self) -> int:
        """Eye babbles the saccade model learned from."""
        return self.learner.saccade_model.updates

    def _start(self):
        """A head pose near home from which both eyes see the toy (the caretaker moves it if none)."""
        learner, cfg = self.learner, self.learner.cfg.saccade
        head = learner.body.head
        for _ in range(learner.cfg.timing.view_tries):
            pan, tilt = (s.home + learner.rng.uniform(-cfg.start_spread, cfg.start_spread) for s in head.specs.values())
            learner.eyes.turn(pan, tilt)
            look = learner.eyes.look()
            if look.both:
                return look
        learner.body.playground.remove_toys()
        learner.body.playground.scatter(1, learner.body.playground.regions["reach"])
        learner.clock.sleep(learner.cfg.timing.toy_settle_s)
        return None

    def _trial(self) -> float | None:
        """Babble the eyes once (learning), then make one predicted saccade (acting); returns the
        retinal offset left after the saccade in half image widths, or None if no toy was in view."""
        learner, cfg = self.learner, self.learner.cfg.saccade
        look = self._start()
        if look is None:
            return None
        move = learner.rng.normal(0.0, cfg.babble_std, 2)
        q = look.frame.head
        learner.eyes.turn(q["pan"] + move[0], q["tilt"] + move[1])
        after = learner.eyes.look()
        if not after.both:
            return None
        actual = np.array([after.frame.head["pan"] - q["pan"], after.frame.head["tilt"] - q["tilt"]])
        learner.saccade_model.learn(actual, look.offset, after.offset, q["tilt"])
        result = learner.eyes.saccade(after)
        if result.offset is None:
            return 1.0
        half_width = learner.body.head.camera_model.left.width / 2
        return min(1.0, learner.eyes.native_px(result.offset) / half_width)

    def run_epoch(self, i: int) -> float:
        if not self.ready:
            self.learner.body.lift("eye_joint")
            self.ready = True
        trials = [self._trial() for _ in range(self.learner.cfg.saccade.trials_per_epoch)]
        done = [t for t in trials if t is not None]
        g = float(np.mean(done)) if done else 1.0
        self.learner.mark_time(i)
        return g


class _ReachStage:
    """Shared by hand-eye and near-body: collect a pool of (visual position, arm joints), train R1."""

    pool_name = ""
    # Joints whose babbled value becomes the sample's (near-body: the wrist is where the floor stopped it).
    babble_kept = ("shoulder", "elbow")

    def __init__(self, learner: Learner):
        self.learner = learner
        self.data: Split | None = None
        self.cfg = getattr(learner.cfg, self.pool_name)
        self.outcomes: dict[str, int] = {}  # why tries gave no sample
        self.tries = 0
        self.train_error: list[float] = []
        self.test_error: list[float] = []

    @property
    def pool(self) -> SamplePool:
        return self.learner.pools[self.pool_name]

    @property
    def fleet_name(self) -> str:
        return self.pool_name

    @property
    def samples(self) -> int:
        return len(self.pool)

    def grip_toy(self) -> None:
        """The caretaker takes away a dropped toy; the free joints rise to their home pose; a toy is
        put in the hand."""
        self.learner.body.playground.remove_toys()
        arm = self.learner.body.arm
        arm.move({j: arm.specs[j].home for j in self.cfg.ranges}, timeout=self.learner.cfg.timing.arm_move_s)
        self.learner.body.playground.place_in_gripper()

    def babble(self) -> dict[str, float]:
        """A random pose of the free joints, within the arm movement range of this stage: of
        ``candidates`` uniform draws, the one farthest (in normalised joint units, over the joints
        whose babbled value the sample keeps) from the samples already in the pool. Drawn in the
        arm's joint order, not the table's: a resumed run reads its profile back from config.json,
        whose keys are sorted, and must draw the same poses."""
        ranges = self.cfg.ranges
        draws = [{j: self.learner.rng.uniform(*ranges[j]) for j in ARM_JOINTS if j in ranges}
                 for _ in range(self.cfg.candidates)]
        if len(draws) == 1 or not len(self.pool):
            return draws[0]
        specs = self.learner.joints.specs
        kept = [i for i, s in enumerate(specs) if s.name in self.babble_kept]
        seen = np.array(self.pool.outputs)[:, kept]

        def novelty(q: dict[str, float]) -> float:
            unit = np.array([specs[i].normalise(q[specs[i].name]) for i in kept])
            return float(np.min(np.linalg.norm(seen - unit, axis=1)))

        return max(draws, key=novelty)

    def sample(self) -> tuple[np.ndarray, dict[str, float]] | str:
        """One (raw visual position, joints) sample, or why there is none this time."""
        raise NotImplementedError

    def attempt(self) -> tuple[np.ndarray, dict[str, float]] | str:
        """One try (the driver's robot's or a fleet's body's): :meth:`sample`, then a dropped toy seated again."""
        result = self.sample()
        if isinstance(result, str) and not self.learner.body.arm.tactile().contact:
            self.grip_toy()
        return result

    def collect(self) -> None:
        learner = self.learner
        target = self.cfg.train_samples + self.cfg.validation_samples + self.cfg.test_samples
        self.grip_toy()
        for robot, result in tries_in_rounds(self, lambda: len(self.pool) >= target):
            self.tries += 1
            if self.tries > 4 * target:
                raise LearningError(f"{self.pool_name}: only {len(self.pool)} of {target} samples after "
                                   f"{self.tries - 1} tries (misses: {counts_in_words(self.outcomes)})")
            if result is HERE:
                result = self.attempt()
            learner.sink.end_try(self.pool_name, self.constraint.name, *(
                (result, None) if isinstance(result, str) else ("sample", {"P": result[0], "joints": result[1]})),
                robot=robot)
            if isinstance(result, str):
                self.outcomes[result] = self.outcomes.get(result, 0) + 1
                continue
            P, q = result
            self.pool.add(learner.visual.normalise(P), learner.joints.normalise(q))
            learner.sink.log_points(f"visual_space/{self.pool_name}", np.array(self.pool.inputs))
            learner.sink.log_scalar(f"samples/{self.pool_name}", len(self.pool))
            learner.mark_time(len(self.pool))
        learner.sink.log_event(f"{self.pool_name}: {len(self.pool)} samples from {self.tries} tries; "
                         f"misses: {counts_in_words(self.outcomes)}")

    def prepare(self) -> None:
        raise NotImplementedError

    def run_epoch(self, i: int) -> float:
        if self.data is None:
            self.prepare()
            self.collect()
            self.data = self.learner.reach_split(self.pool_name)
            self.init_network(self.data.X)
        r1, d = self.learner.r1, self.data
        train_error = r1.train_epoch(d.X, d.Y, batch_size=self.learner.cfg.r1.batch_size or None)
        return record_epoch(self, "R1", f"{self.pool_name}_", r1, d, train_error)

    def init_network(self, X: np.ndarray) -> None:
        raise NotImplementedError


class HandEyeStage(_ReachStage):
    """Motor babbling of shoulder and elbow with a toy in the hand; each fixated position is a sample."""

    constraint: Constraint = CONSTRAINTS["shoulder_elbow"]
    pool_name = "hand_eye"

    def prepare(self) -> None:
        learner = self.learner
        learner.body.lift("shoulder_elbow")
        # The wrist stays locked, held at its fixed angle.
        learner.body.hold_locked_at({"wrist": learner.cfg.wrist_fixed}, timeout=learner.cfg.timing.arm_move_s)

    def sample(self):
        learner = self.learner
        learner.body.arm.move(self.babble(), timeout=learner.cfg.timing.arm_move_s)
        if not learner.body.arm.tactile().contact:
            return "dropped the toy"
        fix = find_toy(learner, move_arm=False)  # the toy is in the hand
        if not fix.ok:
            return "could not fixate"
        return fix.P, learner.body.arm.read()

    def init_network(self, X: np.ndarray) -> None:
        self.learner.r1.init(X, n_out=4)


class NearBodyStage(_ReachStage):
    """With the wrist and gripper free the hand hides a held toy from the eyes, so the robot plays
    put-down-and-pick-up: it babbles shoulder and elbow, folds the wrist down from the low end of
    its range until the toy meets the floor (touch feels the floor push back), lets go, parks the
    arm, looks at the toy on the floor, and picks it up again with the same joints. Touch after the
    lift says whether the pick-up worked; only confirmed grasps become samples (the toy's visual
    position on the floor, the joints that grasped it)."""

    constraint: Constraint = CONSTRAINTS["wrist_gripper"]
    pool_name = "near_body"

    def prepare(self) -> None:
        self.learner.body.lift("wrist_gripper")

    def sample(self):
        learner = self.learner
        q = self.babble()
        wrist_start, wrist_limit = self.cfg.ranges["wrist"]
        # Unfold first: a hand left folded down by a try that did not reach the floor curls under the
        # chassis, and swinging it there shoves the whole robot (by up to 16 cm and 0.4 rad, measured).
        wait = learner.cfg.timing.arm_move_s
        learner.body.arm.move({"wrist": wrist_start}, timeout=wait)
        learner.body.arm.move(q | {"wrist": wrist_start}, timeout=wait)
        if not learner.body.arm.tactile().contact:
            return "dropped the toy"
        if not lower_to_floor(learner, wrist_limit):
            # Held too high in the hand to reach the floor (or dropped): the caretaker seats it anew.
            self.grip_toy()
            return "toy did not reach the floor"
        put_down = learner.body.arm.read()
        release(learner, put_down)
        fix = find_toy(learner)
        if not fix.ok:
            return "could not fixate"
        attempt = grasp_at(learner, put_down)
        if not attempt.success:
            return "pick-up failed"
        return fix.P, learner.body.arm.read() | {n: put_down[n] for n in ("shoulder", "elbow", "wrist")}

    def init_network(self, X: np.ndarray) -> None:
        # Keep what hand-eye learned: the centres move to the new samples, the weights stay.
        r1 = self.learner.r1
        if r1.initialised:
            r1.refit_centres(X)
        else:
            r1.init(X, n_out=4)


class MobileStage:
    constraint: Constraint = CONSTRAINTS["wheel"]
    fleet_name = "mobile"

    def __init__(self, learner: Learner):
        self.learner = learner
        self.data: Split | None = None
        self.tries = 0  # walks started
        self.train_error: list[float] = []
        self.test_error: list[float] = []

    @property
    def samples(self) -> int:
        """Random walks that brought a toy into reach."""
        return len(self.learner.pools["mobile"])

    def prepare(self) -> None:
        self.learner.body.lift("wheel")
        self.learner.sink.log_event("game switched: simple -> complex (toys beyond reach, wheels free)")

    def attempt(self):
        """One random walk (the driver's robot's or a fleet's body's try)."""
        return random_walk_sample(self.learner)

    def collect(self) -> None:
        learner, cfg = self.learner, self.learner.cfg.mobile
        pool = learner.pools["mobile"]
        target = cfg.train_walks + cfg.validation_walks + cfg.test_walks
        ends = []
        for robot, sample in tries_in_rounds(self, lambda: len(pool) >= target):
            self.tries += 1
            if self.tries > 10 * target:
                raise LearningError(f"mobile: only {len(pool)} of {target} walks reached a toy in "
                                   f"{self.tries - 1} tries")
            if sample is HERE:
                sample = self.attempt()
            learner.sink.end_try("mobile", self.constraint.name, *(
                ("no toy in reach", None) if sample is None else
                ("sample", {"PA": sample[0], "MA": sample[1], "P_end": sample[2]})), robot=robot)
            if sample is None:
                continue
            PA, MA, P_end = sample
            pool.add(PA, MA)
            ends.append(P_end)
            learner.sink.log_scalar("samples/mobile", len(pool))
            learner.mark_time(len(pool))
        learner.reach_goal = np.mean(ends, axis=0)
        learner.sink.log_event(f"mobile: {len(pool)} walks reached a toy out of {self.tries} started")

    def run_epoch(self, i: int) -> float:
        learner = self.learner
        if self.data is None:
            self.prepare()
            self.collect()
            self.data = learner.encoded_walks()
            learner.r2.init(self.data.X, n_out=2)
        d = self.data
        train_error = learner.r2.train_epoch(d.X, d.Y, batch_size=learner.cfg.r2.batch_size or None)
        return record_epoch(self, "R2", "", learner.r2, d, train_error)


def record_epoch(stage: _ReachStage | MobileStage, net_name: str, prefix: str, net, d: Split,
                 train_error: float) -> float:
    """After one epoch of training (``train_error``: the epoch's own): G on the validation set
    (returned: what LCAS decides on), and the training and test errors kept and logged for the
    figures only."""
    g = net.mae(d.X_val, d.Y_val)
    stage.train_error.append(train_error)
    stage.test_error.append(net.mae(d.X_test, d.Y_test))
    sink = stage.learner.sink
    sink.log_scalar(f"networks/{net_name}/{prefix}train_error", stage.train_error[-1])
    sink.log_scalar(f"networks/{net_name}/{prefix}validation_error", g)
    sink.log_scalar(f"networks/{net_name}/{prefix}test_error", stage.test_error[-1])
    return g


class LiftedWithNext:
    """The direct curriculum (the paper's Fig. 9 comparison): shoulder and elbow are freed together
    with wrist and gripper, so there is no hand-eye stage; R1 learns from the all-joints pool alone."""

    constraint: Constraint = CONSTRAINTS["shoulder_elbow"]
    skipped = "direct curriculum: lifted together with wrist_gripper, no stage of its own"
    samples = 0

    def __init__(self, learner: Learner):
        self.learner = learner

    def lift(self) -> None:
        self.learner.body.lift(self.constraint.name)

    def run_epoch(self, i: int) -> float:
        raise AssertionError("a stage lifted with the next one has no epochs")


CURRICULA = ("developmental", "direct")


def build_stages(learner: Learner, curriculum: str = "developmental") -> list:
    """The five stages in Table 3 order; ``direct`` replaces hand-eye with :class:`LiftedWithNext`."""
    if curriculum not in CURRICULA:
        raise ValueError(f"unknown curriculum {curriculum!r} (expected one of {', '.join(CURRICULA)})")
    reach = LiftedWithNext(learner) if curriculum == "direct" else HandEyeStage(learner)
    return [FixationStage(learner), SaccadeStage(learner), reach, NearBodyStage(learner), MobileStage(learner)]
