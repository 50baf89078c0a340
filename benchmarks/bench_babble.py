"""Steered against plain babbling: the same seeds learned with ``candidates`` = 1 and = N in both
reach stages, each run then playing the same fresh placements of both games.

Run: python -m benchmarks.bench_babble [--profile quick] [--seeds 0 1 2 3] [--candidates 8]
     [--trials 60] [--jobs 2] [--out DIR]   (not a test; publishes docs/results/babble-PROFILE.md)

A run folder that already holds its evaluation is read, not run again, so an interrupted benchmark
continues. "toy not in reach" counts the toys the robot declined because its near-body pool has no
sample close to where it sees them: the holes steering is meant to fill.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.results import publish, table

NOT_IN_REACH = "toy not in reach"


def variant_profile(out: Path, profile: str, candidates: int) -> Path:
    path = out / f"{profile}-candidates-{candidates}.toml"
    path.write_text(f'extends = "{profile}"\n\n[hand_eye]\ncandidates = {candidates}\n\n'
                    f"[near_body]\ncandidates = {candidates}\n")
    return path


def run(profile: Path, seed: int, trials: int, out: Path) -> dict:
    """Learn once, then evaluate ``trials`` placements per game (evaluation seed = seed + 1000)."""
    run_dir = out / f"{profile.stem}-s{seed}"
    evaluation = run_dir / f"evaluation-s{seed + 1000}.json"
    log = out / f"{profile.stem}-s{seed}.log"
    if not evaluation.is_file():
        with open(log, "w") as f:
            for cmd in (["--backend", "sim", "--profile", str(profile), "--seed", str(seed), "--out", str(run_dir),
                         "--rerun", "off"],
                        ["evaluate", "--run", str(run_dir), "--trials", str(trials)]):
                if subprocess.run([sys.executable, "-m", "devlearn", *cmd], stdout=f, stderr=subprocess.STDOUT,
                                  cwd=Path(__file__).resolve().parents[1]).returncode:
                    raise SystemExit(f"{profile.stem} seed {seed}: devlearn failed; see {log}")
    report = json.loads((run_dir / "report.json").read_text())
    games = json.loads(evaluation.read_text())["evaluation"]
    return {"saturated": all(s["saturated"] for s in report["stages"]), "R1": report["networks"]["R1"]["test_error"],
            **{f"{g}_{k}": v for g, ev in games.items()
               for k, v in (("held", ev["successes"]), ("trials", ev["trials"]),
                            ("not_in_reach", ev["failures"].get(NOT_IN_REACH, 0)))}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--candidates", type=int, default=8)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/bench-babble"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    variants = {c: variant_profile(args.out, args.profile, c) for c in (1, args.candidates)}
    jobs = [(c, s) for s in args.seeds for c in variants]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = dict(zip(jobs, pool.map(lambda j: run(variants[j[0]], j[1], args.trials, args.out), jobs),
                           strict=True))
    rows = []
    for c in variants:
        per = [results[(c, s)] for s in args.seeds]
        for game in ("near_body", "mobile"):
            held, trials = sum(r[f"{game}_held"] for r in per), sum(r[f"{game}_trials"] for r in per)
            rows.append((c, game, f"{held}/{trials} ({100 * held / trials:.1f} %)",
                         " ".join(f"{r[f'{game}_held']}" for r in per), sum(r[f"{game}_not_in_reach"] for r in per),
                         f"{np.mean([r['R1'] for r in per]):.4f}", sum(r["saturated"] for r in per)))
    body = (f"Profile `{args.profile}`, seeds {', '.join(map(str, args.seeds))}, {args.trials} fresh placements per "
            f"game and run (evaluation seed = seed + 1000, the same placements for both variants). candidates = 1 is "
            "plain random babbling.\n\n"
            + table(("candidates", "game", "held", "held per seed", NOT_IN_REACH, "R1 test error (mean)",
                     "runs all saturated"), rows))
    print(body)
    publish(f"babble-{args.profile}", f"Steered babbling against plain (`{args.profile}`)", body)


if __name__ == "__main__":
    main()
