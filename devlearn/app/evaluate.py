"""``devlearn evaluate --run DIR``: new games with fresh toy placements, learned skills only."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console

from devlearn.app.options import add_fleet_arguments, add_set_argument, robot_options
from devlearn.app.run import make_recorder
from devlearn.errors import UsageError
from devlearn.learning.curriculum import Curriculum, RunSpec
from devlearn.learning.evaluation import evaluate
from devlearn.learning.fleet import Bodies, check_robots, fleet_of
from devlearn.learning.hand import learn_hand
from devlearn.learning.skills import learn_toy_appearance
from devlearn.recording.progress import ProgressSink
from devlearn.recording.telemetry import NullSink, counts_in_words
from devlearn.runs.checkpoint import CheckpointError, config_fingerprint, write_json_atomic
from devlearn.runs.folder import read_run_config, saved_robot_path
from devlearn.runs.profile import CLOSED_LOOP, apply_settings, closed_loop_settings
from robot_hal import configfile, create_robot

MAX_TRIALS = 100_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", type=Path, required=True, metavar="DIR", help="a finished run folder")
    parser.add_argument("--trials", type=int, default=None,
                        help="trials per game (default: the profile's evaluation counts)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the new placements (default: run seed + 1000)")
    parser.add_argument("--tracking", choices=("on", "off"), default=None,
                        help="the fixation filter on or off (default: as the run learned); writes "
                             "evaluation-s<seed>-tracking-<on|off>.json, to compare the same games")
    parser.add_argument("--loop", choices=("open", "closed"), default="open",
                        help="open: the paper's grasps, R1 and R2 trusted blind; closed: the arm and the "
                             "approach corrected from the hand marker (needs robot.marker); writes "
                             "evaluation-s<seed>-loop-closed.json")
    parser.add_argument("--rerun", choices=("off", "save"), default="off",
                        help="save: record the games (the eyes' detections, the marker's, every correction) "
                             "beside the evaluation file as a Rerun .rrd")
    add_fleet_arguments(parser, 1, "N simulated robots play the games at once, each in a world of its own (open loop)")
    parser.add_argument("--gui", action="store_true", help="sim only: open the PyBullet window")
    add_set_argument(parser)
    parser.set_defaults(func=run)


def evaluation_path(run: Path, seed: int, tracking: str | None, loop: str, settings: dict) -> Path:
    """Where the games of ``seed`` are written: one file per seed, filter, loop and settings."""
    tag = "-set-" + config_fingerprint(settings)[:8] if settings else ""
    return run / (f"evaluation-s{seed}{'' if tracking is None else '-tracking-' + tracking}"
                  f"{'-loop-closed' if loop == 'closed' else ''}{tag}.json")


def run(args: argparse.Namespace) -> int:
    saved, cfg = read_run_config(args.run, "--run")
    seed = (saved["seed"] + 1000) % 2 ** 32 if args.seed is None else args.seed
    if args.trials is not None and not 1 <= args.trials <= MAX_TRIALS:
        raise UsageError(f"--trials {args.trials}: expected 1..{MAX_TRIALS}")
    if args.tracking is not None:
        cfg = replace(cfg, tracking=replace(cfg.tracking, enabled=args.tracking == "on"))
    # The skills play with the settings; the networks stay the run's (a key they depend on fails restore).
    loop_set = [s for s in args.set if s.strip().startswith(CLOSED_LOOP)]
    cfg, settings = apply_settings(cfg, [s for s in args.set if s not in loop_set])
    closed_loop, loop_settings = closed_loop_settings(loop_set)
    settings = {**settings, **loop_settings}
    out_path = evaluation_path(args.run, seed, args.tracking, args.loop, settings)
    if out_path.exists():  # an evaluation is never overwritten: another seed plays other games
        raise UsageError(f"--run {args.run}: {out_path.name} exists already (choose another --seed)")
    check_robots(args.robots, saved["backend"], args.address)
    if args.robots > 1 and args.loop == "closed":
        raise UsageError(f"--robots {args.robots}: the closed loop learns its hand model on one body; "
                         "evaluate it with --robots 1")
    robot_path = saved_robot_path(saved, args.run, "--run")
    robot = create_robot(saved["backend"], robot_path, seed=seed, **robot_options(args))
    if args.loop == "closed" and robot.description.marker is None:
        raise UsageError(f"--loop closed: the robot of {args.run} ({robot_path}) has no hand marker; add a "
                         f"[robot.marker] table (docs/hardware.md, 'The hand marker') or use --loop open")
    spec = RunSpec.from_saved(saved)
    console = Console(stderr=True)
    recorder = make_recorder(args.rerun, None, out_path.with_suffix(".rrd"), cfg.recording.image_every,
                             robots=args.robots)
    sink = recorder or NullSink()
    curriculum = Curriculum(robot, cfg, spec, args.run, sink, saved["fingerprint"])
    try:
        try:  # the checkpoint is checked whole before the robot connects
            if curriculum.restore(world=False) < len(curriculum.stages):
                raise UsageError(f"--run {args.run}: the curriculum has not finished (resume it first)")
        except CheckpointError as e:
            raise UsageError(str(e)) from None
        result, hand = _play(args, robot, robot_path, curriculum, cfg, closed_loop, seed, sink, console)
    finally:
        sink.close()
    out = {"seed": seed, "tracking": cfg.tracking.enabled, "set": settings, "loop": args.loop,
           "hand": None if hand is None else hand.summary(), "evaluation": result}
    write_json_atomic(out_path, out)
    for name, ev in result.items():
        print(f"{name}: {ev['successes']}/{ev['trials']} = {ev['success_rate']:.1%}, "
              f"misses: {counts_in_words(ev['failures'])}")
    if recorder is not None:
        print(f"recording: {out_path.with_suffix('.rrd')}")
    return 0


def _play(args, robot, robot_path, curriculum, cfg, closed_loop, seed, sink, console):
    """The games on the connected robot (and the fleet's other bodies): the toy shown first, the hand
    learned for a closed loop."""
    spec = curriculum.spec
    bodies = Bodies(args.robots, spec.backend, robot_path, spec.robot, seed, configfile.to_plain(cfg), spec.curriculum,
                    args.address)
    with robot, fleet_of(bodies) as fleet:
        curriculum.attach(fleet)
        sink.describe_robot(robot)
        curriculum.learner.rng = np.random.default_rng(seed)
        if cfg.vision.appearance == "learned":
            # New games may bring a new toy (in the sim, each seed's toys have a colour of their own):
            # the caretaker shows it first, as at the start of the run.
            learn_toy_appearance(curriculum.learner)
        hand = learn_hand(curriculum.learner, closed_loop) if args.loop == "closed" else None
        near = args.trials or cfg.evaluation.near_body_trials
        mobile = args.trials or cfg.evaluation.mobile_trials
        # A bar per game on a terminal; piped, only the one line per game below.
        progress = ProgressSink(console, cfg) if console.is_terminal else None
        try:
            result = evaluate(curriculum.learner, near, mobile, progress and progress.evaluation, hand)
        finally:
            if progress is not None:
                progress.close()
    return result, hand
