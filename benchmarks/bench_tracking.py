"""The fixation filter against the same games without it (issue 13), with the sim's noisy cameras.

    python -m benchmarks.bench_tracking --profile default --seeds 0 1 2 3 4 --trials 100 --out runs/bench-tracking

Per seed: one learner run (as bench_learner.py makes it, with the profile's own filter setting), then
``devlearn evaluate`` twice on the same fresh placements (``--seed``), with the filter on and off,
``--trials`` per game. Tabulates grasp success, the looks each trial cost, failed fixations, and
from the filter: rejected detections, coasted looks and fixations recovered after coasting, per 100
trials. Publishes docs/results/tracking-PROFILE.md. Finished runs and evaluations are read, not run
again, so an interrupted benchmark continues.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.bench_learner import run_seed
from benchmarks.results import publish, table

EVAL_SEED = 5000  # placements of the evaluations: seed + this, the same with the filter on and off


def evaluation(run_dir: Path, trials: int, seed: int, tracking: str) -> dict:
    path = run_dir / f"evaluation-s{seed}-tracking-{tracking}.json"
    if not path.is_file():
        cmd = [sys.executable, "-m", "devlearn", "evaluate", "--run", str(run_dir), "--trials", str(trials),
               "--seed", str(seed), "--tracking", tracking]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{run_dir} evaluate --tracking {tracking}: exit {done.returncode}: "
                             f"{done.stderr.strip().splitlines()[-1:]}")
    return json.loads(path.read_text())["evaluation"]


def per_seed(profile: str, seed: int, trials: int, out: Path) -> dict:
    run_dir = run_seed(profile, seed, out)
    report = json.loads((run_dir / "report.json").read_text())
    learned = json.loads((run_dir / "config.json").read_text())["learner"]["tracking"]["enabled"]
    row = {"seed": seed, "learned_with_filter": learned, "near_body_error": report["networks"]["R1"]["test_error"],
           "all_saturated": all(s["saturated"] for s in report["stages"]),
           "look_std_px": report["tracking"]["look_std_px"], "wall_s": report["wall_s"]}
    for tracking in ("on", "off"):
        for game, ev in evaluation(run_dir, trials, seed + EVAL_SEED, tracking).items():
            eyes, n = ev["eyes"], ev["trials"]
            row[f"{game}_{tracking}"] = {
                "success": ev["success_rate"], "trials": n, "failures": ev["failures"],
                **{f"{k}_per_100": 100 * eyes[k] / n for k in ("looks", "failed", "rejected", "coasted", "recovered")},
            }
    return row


def mean_std(values) -> str:
    v = np.asarray(values, dtype=float)
    std = v.std(ddof=1) if len(v) > 1 else 0.0
    return f"{v.mean():.0f} ± {std:.0f}" if abs(v.mean()) >= 100 else f"{v.mean():.3g} ± {std:.2g}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/bench-tracking"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(lambda s: per_seed(args.profile, s, args.trials, args.out), args.seeds))
    (args.out / f"summary-{args.profile}.json").write_text(json.dumps(rows, indent=1))

    flags = {r["learned_with_filter"] for r in rows}
    learned = "on" if flags == {True} else "off" if flags == {False} else "on for some seeds"
    header = ["game", "filter", "success", "looks /100 trials", "failed fixations /100", "rejected /100",
              "coasted /100", "recovered /100", "failures (all seeds)"]
    lines = []
    for game in ("near_body", "mobile"):
        for tracking in ("on", "off"):
            cells = [r[f"{game}_{tracking}"] for r in rows]
            failures: dict[str, int] = {}
            for c in cells:
                for reason, k in c["failures"].items():
                    failures[reason] = failures.get(reason, 0) + k
            lines.append([game, tracking, mean_std([c["success"] for c in cells])]
                         + [mean_std([c[f"{k}_per_100"] for c in cells])
                            for k in ("looks", "failed", "rejected", "coasted", "recovered")]
                         + ["; ".join(f"{k} {v}" for k, v in sorted(failures.items())) or "-"])
    seeds = [[r["seed"], f"{r['near_body_error']:.4f}", r["all_saturated"], f"{r['look_std_px']:.3f}",
              *(f"{r[f'{g}_{t}']['success']:.2f}" for g in ("near_body", "mobile") for t in ("on", "off")),
              f"{r['wall_s']:.0f}"] for r in rows]
    body = (f"`{args.profile}` profile with the sim's noisy cameras (config/sim.toml), seeds "
            f"{', '.join(map(str, args.seeds))}: each seed learned once (with the filter {learned}), then played "
            f"{args.trials} fresh placements per game twice, with the filter on and off (the same placements, "
            f"evaluation seed = seed + {EVAL_SEED}). Cells are mean ± std over the {len(rows)} seeds; counts are "
            f"per 100 trials.\n\n" + table(header, lines) + "\n\nPer seed (success: near-body on/off, mobile "
            "on/off; look_std_px: one look's error as stage 1 measured it, floored at tracking.measurement_floor_px):"
            "\n\n" + table(["seed", "R1 error", "all saturated", "look_std_px", "near on", "near off", "mobile on",
                            "mobile off", "run wall s"], seeds))
    print(body)
    publish(f"tracking-{args.profile}", f"The fixation filter, on and off (`{args.profile}`)", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
