"""Target of the experiments issue: N runs through a local Ray at least 1.8x faster than the same N
runs one after another, measured side by side in one benchmark run.

    python -m benchmarks.bench_experiments --n 4 --profile quick --out runs/bench-experiments

Serial: ``devlearn --backend sim --profile P --seed s --rerun off`` for s = 0..N-1, one after another.
Ray: ``devlearn experiment run`` of the same N runs (one spec, developmental, seeds 0..N-1) on a local
Ray with one worker per CPU, wall time including Ray's start. The run folders of both must agree
(same report figures), so the speed-up compares the same work. Publishes the table to
docs/results/experiments-speedup.md (benchmarks/results.py: stamped with commit, machine and date).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.results import publish, table

ROOT = Path(__file__).resolve().parents[1]


TARGET = 1.8


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


def serial(profile: str, n: int, out: Path) -> tuple[float, list[float]]:
    t0 = time.monotonic()
    walls = []
    for seed in range(n):
        t = time.monotonic()
        subprocess.run(cli("--backend", "sim", "--profile", profile, "--seed", str(seed), "--rerun", "off",
                           "--out", str(out / f"s{seed}")), check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        walls.append(time.monotonic() - t)
    return time.monotonic() - t0, walls


def through_ray(profile: str, n: int, out: Path, workers: int) -> tuple[float, list[float]]:
    spec = out / "bench.toml"
    spec.parent.mkdir(parents=True, exist_ok=True)
    profile_value = str(Path(profile).resolve()) if profile.endswith(".toml") else profile
    spec.write_text(f'name = "bench"\nprofile = {json.dumps(profile_value)}\nseeds = {{start = 0, count = {n}}}\n'
                    'curricula = ["developmental"]\n')
    t0 = time.monotonic()
    subprocess.run(cli("experiment", "run", str(spec), "--out", str(out / "exp"), "--workers", str(workers)),
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.monotonic() - t0
    attempts = json.loads((out / "exp" / "attempts.json").read_text())
    return wall, [a["wall_s"] for a in attempts.values()]


def same_results(out: Path, n: int) -> bool:
    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if k not in ("wall_s", "cpu_s")}
        return [strip(v) for v in o] if isinstance(o, list) else o

    for seed in range(n):
        a = json.loads((out / "serial" / f"s{seed}" / "report.json").read_text())
        b = json.loads((out / "ray" / "exp" / "runs" / f"developmental-s{seed}" / "report.json").read_text())
        if strip(a) != strip(b):
            return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=Path("runs/bench-experiments"))
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    s_wall, s_runs = serial(args.profile, args.n, args.out / "serial")
    r_wall, r_runs = through_ray(args.profile, args.n, args.out / "ray", args.workers)
    speedup = s_wall / r_wall
    agree = same_results(args.out, args.n)
    body = "\n\n".join([
        f"N = {args.n} `{args.profile}` runs (developmental, seeds 0..{args.n - 1}), in one benchmark run.",
        table(("", "wall s", "per run s (mean, min-max)"), [
            ("one after another", f"{s_wall:.1f}",
             f"{sum(s_runs) / len(s_runs):.1f} ({min(s_runs):.1f}-{max(s_runs):.1f})"),
            (f"local Ray, {args.workers} workers (incl. Ray start)", f"{r_wall:.1f}",
             f"{sum(r_runs) / len(r_runs):.1f} ({min(r_runs):.1f}-{max(r_runs):.1f})")]),
        f"Speed-up {speedup:.2f}x (target >= {TARGET}x: {'met' if speedup >= TARGET else 'NOT met'}). "
        f"Reports of the two ways {'agree' if agree else 'DIFFER'} (all but wall times)."])
    print(body)
    publish("experiments-speedup", "Experiments: local Ray against one run after another", body)
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
