"""The skills the stages build and the games use: finding a toy, random walks that teach R2,
reaching and grasping with R1, and approaching a far toy with R2. Only sensed data is used; the
oracle appears nowhere here."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from devlearn.errors import LearningError
from devlearn.learning.learner import Learner
from devlearn.perception.appearance import AppearanceError, ToyAppearance
from devlearn.perception.look import Fixation

# How many times the toy is put in the hand before the robot gives up learning what it looks like.
APPEARANCE_TRIES = 3


def learn_toy_appearance(learner: Learner) -> ToyAppearance:
    """The caretaker puts a toy in the hand (on the real robot, the operator is prompted): what
    appeared in both eyes, in colours that were not in view before, is the toy. A toy that cannot be
    told from the scene gets one line saying what to change, and the prompt again."""
    body = learner.body
    body.go_home()  # the hand at its home pose is in view of the eyes at theirs
    # Seen at native resolution, whatever the acuity constraint allows: at 40x30 the toy in the hand is
    # a few pixels blended with the red fingers, which pull its hue toward theirs (docs/learner.md).
    acuity = body.resolution
    body.set_resolution(None)
    try:
        return _learn_toy_appearance(learner)
    finally:
        body.set_resolution(acuity)


def _learn_toy_appearance(learner: Learner) -> ToyAppearance:
    body, eyes = learner.body, learner.eyes
    for attempt in range(1, APPEARANCE_TRIES + 1):
        if attempt > 1:
            body.playground.remove_toys()
        before = body.head.capture()
        body.playground.place_in_gripper()
        after = body.head.capture()
        try:
            appearance = eyes.learn_appearance(before, after)
        except AppearanceError as e:
            problem = (f"the toy put in the hand was not seen ({e}): use a toy of a colour unlike the floor "
                       f"and the robot, lit well, held in the open hand in view of the cameras")
            learner.sink.log_event(f"appearance, try {attempt} of {APPEARANCE_TRIES}: {problem}", "WARN")
            continue
        body.playground.remove_toys()
        learner.sink.log_event(f"toy colour learned: hue {2 * appearance.hue:.0f} deg "
                               f"(+-{2 * appearance.half_width:.0f}), saturation >= {appearance.min_saturation:.0f}, "
                               f"value >= {appearance.min_value:.0f}")
        return appearance
    raise LearningError(f"appearance: {problem}")


def find_toy(learner: Learner, move_arm: bool = True) -> Fixation:
    """Fixate a toy: first where the eyes look, then scanning the head over the visual workspace;
    with ``move_arm`` (not while the toy is in the hand), if the arm may be hiding the toy it swings
    to its other side and the scan is repeated."""
    look = learner.eyes.look()
    if look.offset is not None:
        fix = learner.eyes.fixate(look)
        if fix.ok:
            return fix
    v = learner.cfg.vision
    for attempt in range(2 if move_arm else 1):
        if attempt:
            park_arm(learner, learner.body.arm.read()["shoulder"])
        for t in np.linspace(*v.tilt_range, v.scan_tilts):
            for p in np.linspace(*v.pan_range, v.scan_pans):
                learner.eyes.turn(float(p), float(t))
                look = learner.eyes.look()
                if look.offset is not None:
                    fix = learner.eyes.fixate(look)
                    if fix.ok:
                        return fix
    return Fixation(False, None, float("inf"), 0)


def refind(learner: Learner, before: Fixation, turned: np.ndarray) -> Fixation:
    """Fixate the toy again after a drive that turned the wheels by ``turned`` (rad): where the eyes
    look, and if it is not there, where the learned drive-shift model says the drive moved it.
    Each success teaches that model."""
    fix = learner.eyes.fixate()
    if not fix.ok and learner.drive_shift.ready:
        pan, tilt = learner.drive_shift.predict(before.P, turned)
        learner.eyes.turn(float(pan), float(tilt))
        fix = learner.eyes.fixate()
    if fix.ok:
        learner.drive_shift.learn(before.P, turned, fix.P)
    return fix


def in_reach(learner: Learner, P_unit: np.ndarray) -> bool:
    """A toy is within reach when it looks like toys the arm has already been to."""
    pool = learner.pools["near_body"]
    if not len(pool):
        return False
    d = np.linalg.norm(np.array(pool.inputs) - P_unit, axis=1)
    return bool(d.min() <= learner.cfg.mobile.reach_radius)


def random_walk_sample(learner: Learner):
    """One random walk of at most D steps toward a toy placed beyond reach.

    Returns ``(PA_n, MA_n, P_end)`` when the toy came into reach (Eqs 5-6), or None when the walk
    lost the toy or ran out of steps (the toy is then placed anew)."""
    cfg = learner.cfg.mobile
    learner.body.playground.reset()
    learner.sink.log_chassis_reset()
    learner.body.go_home()
    park_arm(learner)
    learner.body.playground.scatter(1, learner.body.playground.regions["beyond_reach"])
    learner.clock.sleep(learner.cfg.timing.toy_settle_s)
    fix = find_toy(learner)
    if not fix.ok:
        return None
    P1 = learner.visual.normalise(fix.P)
    total = np.zeros(2)
    for _ in range(cfg.max_steps):
        forward = learner.rng.uniform(*cfg.step_forward)
        step = forward + learner.rng.uniform(-cfg.step_turn, cfg.step_turn, 2)
        result = learner.body.base.drive({"m1": float(step[0]), "m2": float(step[1])})
        learner.mark_time()
        turned = np.array([result.positions["m1"], result.positions["m2"]])
        total += turned
        fix = refind(learner, fix, turned)
        if not fix.ok:
            return None
        P = learner.visual.normalise(fix.P)
        if in_reach(learner, P):
            return P - P1, total.copy(), P
    return None


@dataclass
class GraspAttempt:
    game: str
    success: bool
    touched: bool
    held_after_lift: bool
    P: list[float] | None
    joints: dict[str, float] | None
    approach_steps: int = 0
    reason: str = ""
    corrections: int = 0  # arm corrections from the hand marker (closed loop only)


def hand_above(learner: Learner, q: dict[str, float]) -> dict[str, float]:
    """Bring the open hand above the joints ``q`` (the elbow raised by ``approach_elbow``): raise,
    swing over, point the hand down, one joint group at a time, so the hand never sweeps low across
    the toy. Returns ``q`` with the gripper open: the pose to descend to."""
    g, wait = learner.cfg.grasp, learner.cfg.timing.arm_move_s
    arm = learner.body.arm
    q = dict(q, gripper=g.open_gripper)
    high = above(learner, q)["elbow"]
    arm.move({"gripper": g.open_gripper, "elbow": min(high, arm.read()["elbow"])}, timeout=wait)
    arm.move({"shoulder": q["shoulder"]}, timeout=wait)
    arm.move({"wrist": q["wrist"], "elbow": high}, timeout=wait)
    return q


def above(learner: Learner, q: dict[str, float]) -> dict[str, float]:
    """The pose above the grasp joints ``q``: the elbow raised by ``approach_elbow``."""
    return dict(q, elbow=q["elbow"] + learner.cfg.grasp.approach_elbow)


def grasp_at(learner: Learner, q: dict[str, float], game: str = "simple") -> GraspAttempt:
    """Open loop, as in the paper: go above the joints ``q`` with the hand open, descend, close,
    lift, and let touch say whether the toy is held."""
    q = hand_above(learner, q)
    learner.body.arm.move(q, timeout=learner.cfg.timing.arm_move_s)
    return close_and_lift(learner, q, game)


def close_and_lift(learner: Learner, q: dict[str, float], game: str) -> GraspAttempt:
    """With the open hand at the grasp joints ``q``: close, lift, and let touch say whether the toy
    is held."""
    g, wait = learner.cfg.grasp, learner.cfg.timing
    arm = learner.body.arm
    arm.move({"gripper": arm.specs["gripper"].lower}, timeout=wait.gripper_move_s)  # stalls on the toy
    touched = learner.body.arm.tactile().contact
    arm.move({"elbow": q["elbow"] + g.lift_elbow}, timeout=wait.arm_move_s)
    held = learner.body.arm.tactile().contact
    return GraspAttempt(game, held, touched, held, None, q)


def reach_and_grasp(learner: Learner, P_unit: np.ndarray, game: str = "simple") -> GraspAttempt:
    """R1 maps the toy's visual position to arm joints; grasp there."""
    q = learner.joints.denormalise(learner.r1.predict(P_unit[None, :])[0])
    attempt = grasp_at(learner, q, game)
    attempt.P = [float(v) for v in P_unit]
    return attempt


def lower_to_floor(learner: Learner, limit: float) -> bool:
    """Fold the wrist down toward ``limit`` in one compliant move (``floor_effort`` of its torque):
    the wrist stops where the held toy meets the floor, without pressing it in or pushing the robot
    away, and holds there. The floor is felt when the wrist stopped short of the limit with the toy
    still in the hand."""
    result = learner.body.arm.move({"wrist": limit}, timeout=learner.cfg.timing.arm_move_s,
                                   effort=learner.cfg.grasp.floor_effort)
    return not result.reached and learner.body.arm.tactile().contact


def park_arm(learner: Learner, away_from: float = 0.0) -> None:
    """Lift the arm and swing it to the side away from ``away_from`` (a shoulder angle), so it
    does not hide toys from the eyes."""
    arm, wait = learner.body.arm, learner.cfg.timing.arm_move_s
    arm.move({"wrist": arm.specs["wrist"].home, "elbow": arm.specs["elbow"].home}, timeout=wait)
    shoulder = arm.specs["shoulder"]
    arm.move({"shoulder": shoulder.lower if away_from >= 0 else shoulder.upper}, timeout=wait)


def release(learner: Learner, put_down: dict[str, float] | None = None) -> None:
    """Let go of a toy on the floor without flicking it away: loosen the grip and let the toy settle
    (a squeezed toy springs out when the fingers open at once), open the hand, lift it almost straight
    up (elbow up, wrist folded by as much: the hand keeps its pitch, so the fingers do not sweep the
    toy), and park the arm away from the toy (raised to its home pose, then swung aside)."""
    g, wait = learner.cfg.grasp, learner.cfg.timing
    arm = learner.body.arm
    now = arm.read()
    arm.move({"gripper": now["gripper"] + g.loosen}, timeout=wait.loosen_move_s)
    learner.clock.sleep(g.settle_s)
    arm.move({"gripper": g.open_gripper}, timeout=wait.gripper_move_s)
    q = put_down or now
    wrist = min(arm.specs["wrist"].upper, now["wrist"] + g.retreat)
    arm.move({"elbow": now["elbow"] - (wrist - now["wrist"]), "wrist": wrist}, timeout=wait.arm_move_s)
    park_arm(learner, q["shoulder"])


def approach(learner: Learner, fix: Fixation, drives: int | None = None,
             step: float | None = None) -> tuple[Fixation, int]:
    """Drive with R2, look, and drive again on what remains, until the toy is within reach or
    ``drives`` (default: the profile's approach iterations) are spent; each drive is logged. With
    ``step`` (rad of wheel turn), each drive is only R2's first ``step`` and the eyes look after it,
    so a poor R2 cannot carry the toy out of view in one go (the closed loop's approach); a toy
    that comes into reach so, at the region's edge, gets R2's remainder too when it is one step."""
    steps = 0
    limit = step or learner.body.base.specs["m1"].max_step
    last = False  # the drive just made was R2's whole remainder
    for k in range(drives or learner.cfg.mobile.approach_iterations):
        P = learner.visual.normalise(fix.P)
        PA = learner.reach_goal - P
        MA = learner.decode_motor(learner.r2.predict(learner.encode_walk(PA)[None, :])[0])
        n = max(1, int(np.ceil(np.max(np.abs(MA)) / limit)))
        # A default run held 91 of 100 mobile toys closed when the stepped approach stopped at the
        # edge of reach, 100 open; driving on to R2's goal lost a paper run's R2 every toy.
        if in_reach(learner, P) and (step is None or last or n > 1):
            return fix, steps
        if k:
            learner.sink.log_event(f"approach, drive {k + 1}: the toy is {np.linalg.norm(PA):.3f} from the reach goal")
        last = n == 1
        turned = np.zeros(2)
        for _ in range(1 if step else n):
            result = learner.body.base.drive({"m1": float(MA[0] / n), "m2": float(MA[1] / n)})
            learner.mark_time()
            turned += np.array([result.positions["m1"], result.positions["m2"]])
            steps += 1
        again = refind(learner, fix, turned)
        fix = again if again.ok else find_toy(learner)
        if not fix.ok:
            return fix, steps
    return fix, steps


def clear_view(learner: Learner, fix: Fixation) -> Fixation:
    """Swing the parked arm to the side away from the toy and fixate again: an arm on the toy's side
    can hide part of it from one eye, which shifts that eye's blob and so the disparity."""
    park_arm(learner, fix.P[0])  # pan and shoulder are both positive to the left
    return learner.eyes.fixate()


def play_round(learner: Learner, game: str, grasp=reach_and_grasp, drive=approach) -> GraspAttempt:
    """One round of a game: find a toy, drive to it with ``drive(learner, fix)`` if it is out of
    reach (and once more if the clear view shows it just outside), grasp it with ``grasp(learner, P,
    game)``: R1 and R2 open loop unless the caller closes the loop (devlearn.learning.hand)."""
    fix = find_toy(learner)
    if not fix.ok:
        return GraspAttempt(game, False, False, False, None, None, reason="toy not found")
    steps = 0
    rounds = 1 + (learner.cfg.mobile.final_approaches if game == "complex" else 0)
    for round_ in range(rounds):
        if game == "complex":
            if round_:
                learner.sink.log_event(f"final approach {round_}: the toy is just outside reach once the view is clear")
            fix, more = drive(learner, fix)
            steps += more
            if not fix.ok:
                return GraspAttempt(game, False, False, False, None, None, steps, "toy lost while approaching")
        fix = clear_view(learner, fix)
        if not fix.ok:
            return GraspAttempt(game, False, False, False, None, None, steps, "toy lost while clearing the view")
        P = learner.visual.normalise(fix.P)
        if in_reach(learner, P):
            break
    else:
        return GraspAttempt(game, False, False, False, [float(v) for v in P], None, steps, "toy not in reach")
    attempt = grasp(learner, P, game)
    attempt.approach_steps = steps
    if not attempt.success:
        attempt.reason = "not held after lift" if attempt.touched else "missed"
    learner.grasps.append(asdict(attempt))
    learner.sink.log_grasp(asdict(attempt))
    return attempt
