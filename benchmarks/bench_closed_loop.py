"""Open loop against closed loop, on the same placements: for each finished run (trained on the robot
with the hand marker), ``devlearn evaluate`` plays ``--trials`` near-body and mobile games with the
loop open (the paper's grasps) and again closed on the marker, with the same evaluation seed, so the
caretaker puts the toys at the same places (the page checks that it did). The closed loop plays with
this commit's closed-loop settings, whatever the run's profile was saved with.

Reports per profile: success in both games, the failures' reasons, the paired difference (toys only
one loop held, with an exact binomial test), the toy's hue (each evaluation seed's toys have a hue of
their own, one no code was tuned for), near-body success by the toy's distance (the reach region's
inner and outer edges), and the seconds a closed-loop grasp adds, as a ratio of CPU time per game.
An evaluation file already in the run folder for the same seed and settings is read, not replayed.

Writes docs/results/closed-loop.md.

    python -m benchmarks.bench_closed_loop RUN [RUN ...] [--trials 100] [--seed 7000] [--jobs 1]
"""

from __future__ import annotations

import argparse
import colorsys
import json
import resource
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import fields
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from backends.sim.config import load_config
from backends.sim.world import toy_colors
from benchmarks.results import publish, table
from devlearn.app.evaluate import evaluation_path
from devlearn.runs.profile import ClosedLoopConfig, closed_loop_settings

LOOPS = ("open", "closed")
# Toys within this (m) are at the same place: the caretaker's draws are the same in both loops, and a
# toy placed beyond reach settles up to 3.5 mm apart after different games before it.
SAME_PLACE = 0.005
GAMES = ("near_body", "mobile")
TARGETS = {"paper": {"near_body": 0.90, "mobile": 0.80}, "default": {"near_body": 0.99, "mobile": 0.99}}
# Near-body placements by distance (m): the reach region is 0.21-0.32 m (config/body.toml).
BANDS = ((0.0, 0.235, "inner edge"), (0.235, 0.295, "middle"), (0.295, 1.0, "outer edge"))


def closed_settings() -> list[str]:
    """This commit's closed-loop settings as --set arguments."""
    defaults = ClosedLoopConfig()
    return [f"closed_loop.{f.name}={getattr(defaults, f.name)}" for f in fields(ClosedLoopConfig)]


def evaluate(run: Path, seed: int, loop: str, trials: int) -> dict:
    settings = closed_settings() if loop == "closed" else []
    path = evaluation_path(run, seed, None, loop, closed_loop_settings(settings)[1])
    cpu = None
    if not path.exists():
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.monotonic()
        cmd = [sys.executable, "-m", "devlearn", "evaluate", "--run", str(run), "--trials", str(trials),
               "--seed", str(seed), "--loop", loop, *[a for s in settings for a in ("--set", s)]]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode:
            raise SystemExit(f"{run}: evaluate --loop {loop} failed: {proc.stderr.strip().splitlines()[-1]}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        timing = {"cpu_s": cpu, "wall_s": time.monotonic() - start}
        path.with_suffix(".timing.json").write_text(json.dumps(timing))
    result = json.loads(path.read_text())
    timing_path = path.with_suffix(".timing.json")
    result["timing"] = json.loads(timing_path.read_text()) if timing_path.exists() else None
    return result


def profile_of(run: Path) -> str:
    return json.loads((run / "config.json").read_text())["learner"]["profile"]


def toy_hue(seed: int) -> float:
    return colorsys.rgb_to_hsv(*toy_colors(load_config(None).sim, seed)[0])[0] * 360


def pct(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.1f} %)" if n else "-"


def summarise(runs: list[Path], results: dict, trials: int) -> str:
    out = []
    by_profile: dict[str, list[Path]] = {}
    for run in runs:
        by_profile.setdefault(profile_of(run), []).append(run)
    for profile, members in by_profile.items():
        out.append(f"### The `{profile}` profile: {len(members)} run(s) x {trials} placements per game\n")
        rows, paired, bands, reasons, times = [], {g: [0, 0, 0] for g in GAMES}, {}, {}, []
        same = total = 0
        for run in members:
            r = {loop: results[(run, loop)] for loop in LOOPS}
            report = json.loads((run / "report.json").read_text())
            nets, stages = report["networks"], report["stages"]
            row = [run.name, f"{nets['R1']['test_error']:.4f} / {nets['R2']['test_error']:.4f}",
                   f"{sum(s['saturated'] for s in stages)} of {len(stages)}", f"{toy_hue(r['open']['seed']):.0f} deg"]
            for game in GAMES:
                for loop in LOOPS:
                    ev = r[loop]["evaluation"][game]
                    row.append(pct(ev["successes"], ev["trials"]))
                    for reason, n in ev["failures"].items():
                        reasons.setdefault((game, loop), {}).setdefault(reason, 0)
                        reasons[(game, loop)][reason] += n
                pairs = zip(r["open"]["evaluation"][game]["attempts"], r["closed"]["evaluation"][game]["attempts"],
                            strict=True)
                for a, b in pairs:
                    total += 1
                    same += bool(np.allclose(a["placement"], b["placement"], atol=SAME_PLACE))
                    paired[game][0] += a["success"] and not b["success"]
                    paired[game][1] += b["success"] and not a["success"]
                    paired[game][2] += 1
                    if game == "near_body":
                        d = float(np.hypot(*a["placement"]))
                        band = next(name for lo, hi, name in BANDS if lo <= d < hi)
                        for loop, att in (("open", a), ("closed", b)):
                            k = bands.setdefault((band, loop), [0, 0])
                            k[0] += att["success"]
                            k[1] += 1
            hand = r["closed"]["hand"]
            row.append(f"{hand['poses']}, goal rms {hand['goal_rms']['grasp']}")
            rows.append(row)
            if r["open"]["timing"] and r["closed"]["timing"]:
                games = sum(r["open"]["evaluation"][g]["trials"] for g in GAMES)
                times.append((r["open"]["timing"]["cpu_s"] / games, r["closed"]["timing"]["cpu_s"] / games))
        header = ["run", "R1 / R2 test error", "stages saturated", "toy hue"] + \
                 [f"{g.replace('_', '-')} {loop}" for g in GAMES for loop in LOOPS] + \
                 ["marker seen at poses (of 40); goal rms at the grasp (pan, tilt, disparity)"]
        out.append(table(header, rows))
        out.append(f"\nThe same placement (within {1000 * SAME_PLACE:.0f} mm) in both loops: {same} of {total} "
                   "games.\n")
        pooled = []
        for game in GAMES:
            k = {loop: sum(results[(run, loop)]["evaluation"][game]["successes"] for run in members) for loop in LOOPS}
            n = sum(results[(run, "open")]["evaluation"][game]["trials"] for run in members)
            per_run = [results[(run, "closed")]["evaluation"][game]["success_rate"] for run in members]
            lost, won, _ = paired[game]
            p = binomtest(won, won + lost).pvalue if won + lost else 1.0
            target = TARGETS.get(profile, {}).get(game)
            verdict = "-" if target is None else (
                f"{'met' if k['closed'] / n >= target else 'not met'} ({100 * target:.0f} %; "
                f"{100 * (k['closed'] / n - target):+.1f} points)")
            spread = 100 * np.std(per_run, ddof=1) if len(per_run) > 1 else 0.0
            pooled.append([game.replace("_", "-"), pct(k["open"], n), pct(k["closed"], n),
                           f"{100 * np.mean(per_run):.1f} +- {spread:.1f} %", f"{won} / {lost}", f"{p:.3g}", verdict])
        out.append(table(["game", "open", "closed", "closed, mean +- std over runs",
                          "only closed held / only open held", "p (exact binomial, paired)", "target, closed"], pooled))
        out.append("\nWhy the toys that were not held were not, all runs:\n")
        words = lambda counts: ", ".join(f"{n} {why}" for why, n in sorted(counts.items())) or "none"  # noqa: E731
        out.append(table(["game", "loop", "reasons"], [[g.replace("_", "-"), loop, words(reasons.get((g, loop), {}))]
                                                       for g in GAMES for loop in LOOPS]))
        out.append("\nNear-body success by the toy's distance from the front axle:\n")
        out.append(table(["distance", "open", "closed"],
                         [[f"{name} ({lo:.3f}-{min(hi, 0.32):.3f} m)", pct(*bands.get((name, "open"), (0, 0))),
                           pct(*bands.get((name, "closed"), (0, 0)))] for lo, hi, name in BANDS]))
        if times:
            o, c = np.mean([t[0] for t in times]), np.mean([t[1] for t in times])
            out.append(f"\nCPU seconds per game (both games, the hand's calibration included in closed): open "
                       f"{o:.2f}, closed {c:.2f}: {c / o:.2f}x, {c - o:+.2f} s a game.\n")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=7000, help="evaluation seed of each run's games")
    parser.add_argument("--jobs", type=int, default=1, help="evaluations at once")
    args = parser.parse_args(argv)
    jobs = [(run, loop) for run in args.runs for loop in LOOPS]
    with ThreadPoolExecutor(args.jobs) as pool:
        done = dict(zip(jobs, pool.map(lambda j: evaluate(j[0], args.seed, j[1], args.trials), jobs), strict=True))
    body = (f"Each run's games with the evaluation seed {args.seed}: the same placements open and closed. "
            f"Closed-loop settings: `{' '.join(closed_settings())}`.\n\n" + summarise(args.runs, done, args.trials))
    path = publish("closed-loop", "Open and closed loop on the same placements", body)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
