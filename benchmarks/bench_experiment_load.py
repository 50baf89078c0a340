"""Target of the robustness issue: an experiment a user starts beside other work still runs.
``devlearn experiment run experiments/quick-smoke.toml`` beside 4 CPU-bound processes must finish in
at most 3x its wall time alone, measured one after the other in one benchmark run.

    python -m benchmarks.bench_experiment_load [--spec experiments/quick-smoke.toml] [--busy 4]

The busy processes are plain Python loops at the default priority, as a user's other programs are;
the experiment's workers run at the driver's priority (``--nice 0``, the default). As a control,
the same is measured for as many plain CPU-bound processes as the experiment has workers: what
any job of that width gets here beside the busy loops, Ray or not (with 2 workers and 4 loops on 2
cores, a fair share alone gives 3x). Publishes docs/results/experiment-under-load.md (stamped with
commit, machine and date).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.results import publish, table

ROOT = Path(__file__).resolve().parents[1]
TARGET = 3.0
BUSY_LOOP = "while True: pass"
# The control's work: a fixed count of empty loop turns per process (about 10 s on this machine).
CONTROL_LOOP = "for _ in range(300_000_000): pass"


def busy(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(n)]


def stop(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        proc.kill()
        proc.wait()


def control_wall(width: int) -> float:
    """Wall seconds until ``width`` processes of the control's fixed work have all finished."""
    t0 = time.monotonic()
    procs = [subprocess.Popen([sys.executable, "-c", CONTROL_LOOP]) for _ in range(width)]
    for proc in procs:
        proc.wait()
    return time.monotonic() - t0


def experiment_wall(spec: Path, out: Path) -> float:
    """Wall seconds of one ``devlearn experiment run`` into a new folder; a failed run stops the benchmark."""
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "devlearn", "experiment", "run", str(spec), "--out", str(out)],
                          capture_output=True, text=True)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        raise SystemExit(f"experiment run {spec} failed (exit {done.returncode}): {done.stderr.strip()[-400:]}")
    return wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=ROOT / "experiments" / "quick-smoke.toml")
    parser.add_argument("--busy", type=int, default=4, help="CPU-bound processes beside the second run")
    parser.add_argument("--width", type=int, default=os.cpu_count() or 1,
                        help="the experiment's workers (its default: one per core), for the control")
    args = parser.parse_args()
    control_alone = control_wall(args.width)
    loops = busy(args.busy)
    try:
        control_loaded = control_wall(args.width)
    finally:
        stop(loops)
    with tempfile.TemporaryDirectory(prefix="bench-experiment-load-") as tmp:
        alone = experiment_wall(args.spec, Path(tmp) / "alone")
        loops = busy(args.busy)
        try:
            loaded = experiment_wall(args.spec, Path(tmp) / "loaded")
        finally:
            stop(loops)
    ratio, control = loaded / alone, control_loaded / control_alone
    verdict = "met" if ratio <= TARGET else f"missed by {ratio - TARGET:.2f}x"
    body = (f"`devlearn experiment run {args.spec.relative_to(ROOT) if args.spec.is_relative_to(ROOT) else args.spec}`"
            f" alone, then beside {args.busy} CPU-bound Python loops at the default priority, one after the "
            f"other on this machine. Target: at most {TARGET:g}x the wall time alone ({verdict}).\n\n"
            + table(["job", "alone, wall s", f"beside {args.busy} busy loops, wall s", "x alone"],
                    [("the experiment", f"{alone:.1f}", f"{loaded:.1f}", f"{ratio:.2f}"),
                     (f"control: {args.width} plain CPU-bound processes", f"{control_alone:.1f}",
                      f"{control_loaded:.1f}", f"{control:.2f}")])
            + f"\n\nThe experiment's slowdown over the control's: {ratio / control:.2f}.")
    publish("experiment-under-load", "An experiment beside other work", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
