"""``devlearn evaluate --run DIR``: new games with fresh toy placements, learned skills only."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rich.console import Console

from robot_hal import create_robot

from ..checkpoint import CheckpointError, write_json_atomic
from ..curriculum import Curriculum, RunSpec
from ..errors import UsageError
from ..evaluation import evaluate
from ..progress import ProgressSink
from ..telemetry import NullSink, counts_in_words
from .common import robot_options
from .run import read_run_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", type=Path, required=True, metavar="DIR", help="a finished run folder")
    parser.add_argument("--trials", type=int, default=None,
                        help="trials per game (default: the profile's evaluation counts)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the new placements (default: run seed + 1000)")
    parser.add_argument("--gui", action="store_true", help="sim only: open the PyBullet window")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    saved, cfg = read_run_config(args.run, "--run")
    seed = saved["seed"] + 1000 if args.seed is None else args.seed
    if args.trials is not None and args.trials < 1:
        raise UsageError(f"--trials {args.trials}: need at least 1")
    robot_path = saved.get("robot_config")
    robot = create_robot(saved["backend"], Path(robot_path) if robot_path else None, seed=seed,
                         **robot_options(args))
    spec = RunSpec.from_saved(saved)
    console = Console(stderr=True)
    with robot:
        curriculum = Curriculum(robot, cfg, spec, args.run, NullSink(), saved["fingerprint"])
        try:
            if curriculum.restore() < len(curriculum.stages):
                raise UsageError(f"--run {args.run}: the curriculum has not finished (resume it first)")
        except CheckpointError as e:
            raise UsageError(str(e)) from None
        curriculum.learner.rng = np.random.default_rng(seed)
        near = args.trials or cfg.evaluation.near_body_trials
        mobile = args.trials or cfg.evaluation.mobile_trials
        # A bar per game on a terminal; piped, only the one line per game below.
        progress = ProgressSink(console, cfg) if console.is_terminal else None
        try:
            result = evaluate(curriculum.learner, near, mobile, progress and progress.evaluation)
        finally:
            if progress is not None:
                progress.close()
    out = {"seed": seed, "evaluation": result}
    write_json_atomic(args.run / f"evaluation-s{seed}.json", out)
    for name, ev in result.items():
        print(f"{name}: {ev['successes']}/{ev['trials']} = {ev['success_rate']:.1%}, "
              f"misses: {counts_in_words(ev['failures'])}")
    return 0
