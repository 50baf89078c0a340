"""Play new games with the learned skills only, and count how many toys were picked up.

Success is the paper's grasp: the toy is held and lifted after one attempt. On hardware that is
touch after the lift; in simulation the oracle also confirms the toy is up (evaluation only)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import partial

from devlearn.learning.fleet import GAME, HERE, tries_in_rounds
from devlearn.learning.hand import HandModel, closed_reach_and_grasp
from devlearn.learning.learner import Learner
from devlearn.learning.skills import approach, park_arm, play_round, release


def _trial(learner: Learner, game: str, hand: HandModel | None) -> dict:
    pg = learner.body.playground
    pg.reset()
    learner.sink.log_chassis_reset()
    learner.body.go_home()
    park_arm(learner)
    pg.scatter(1, pg.regions["reach" if game == "simple" else "beyond_reach"])
    learner.clock.sleep(learner.cfg.timing.trial_settle_s)
    # Ground truth is the evaluation's, never the learner's: it is outside the constraint layer.
    oracle = learner.body.unwrapped.oracle
    placement = None if oracle is None else [round(float(v), 5) for v in oracle.toy_positions()[0][:2]]
    if hand is None:
        attempt = play_round(learner, game)
    else:
        drive = partial(approach, drives=hand.settings.approach_drives, step=hand.settings.drive_step)
        attempt = play_round(learner, game, partial(closed_reach_and_grasp, hand=hand), drive)
    if attempt.success and oracle is not None and not oracle.holding(learner.cfg.grasp.min_lift):
        attempt.success = False
        attempt.reason = "touch said held, but the toy was not lifted"
    release(learner)
    return {**asdict(attempt), "placement": placement}


@dataclass
class Game:
    """One game's trials as a fleet plays them (devlearn.learning.fleet): a trial is a try."""

    learner: Learner
    game: str
    hand: HandModel | None = None

    @property
    def fleet_name(self) -> str:
        return GAME + self.game

    def attempt(self) -> dict:
        return _trial(self.learner, self.game, self.hand)


def evaluate(learner: Learner, near_body_trials: int, mobile_trials: int, progress=None,
             hand: HandModel | None = None) -> dict:
    """Success rates over fresh placements: near-body (toys in reach) and mobile (beyond reach), open
    loop as in the paper, or closed on the hand marker with ``hand``. With a fleet every body plays
    trials of its own world, merged in robot order."""
    results = {}
    for name, game, n in (("near_body", "simple", near_body_trials), ("mobile", "complex", mobile_trials)):
        attempts, looked = [], learner.eyes.stats.as_dict()
        play = Game(learner, game, hand)
        for robot, result in tries_in_rounds(play, lambda a=attempts, n=n: len(a) >= n):
            attempts.append(play.attempt() if result is HERE else result)
            learner.sink.end_try(f"evaluation_{name}", "none", "success" if attempts[-1]["success"]
                                 else attempts[-1]["reason"], attempts[-1], robot=robot)
            if progress is not None:
                progress(name, len(attempts), n, sum(a["success"] for a in attempts))
        successes = sum(a["success"] for a in attempts)
        reasons: dict[str, int] = {}
        for a in attempts:
            if not a["success"]:
                reasons[a["reason"]] = reasons.get(a["reason"], 0) + 1
        results[name] = {"trials": n, "successes": successes, "success_rate": successes / n if n else 0.0,
                         "failures": reasons, "eyes": learner.eyes.stats.since(looked),
                         "corrections": sum(a["corrections"] for a in attempts), "attempts": attempts}
        learner.sink.log_event(f"evaluation {name}: {successes}/{n} toys picked up")
    return results
