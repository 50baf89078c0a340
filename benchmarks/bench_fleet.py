"""One learner, many bodies (issue 26): the same run with --robots 1 and with more, one after the
other on this machine, published to docs/results/fleet.md.

    python -m benchmarks.bench_fleet [--profiles quick default] [--seed 0] [--robots 1 2 4] [--out DIR]

For each profile and N: the run's wall time and its ratio to N = 1's (measured minutes apart on the
same machine: a ratio, not a speed), the collecting stages' tries per second (tries over the
stage's wall time, all bodies together), whether every stage saturated, R1's and R2's test errors
and the evaluation. The target: N = 2 in at most 0.6x the wall time of N = 1.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.results import publish, table

COLLECTING = {"shoulder_elbow": "hand-eye", "wrist_gripper": "near-body", "wheel": "walks"}
TARGET = 0.6


def run(profile: str, seed: int, robots: int, out: Path) -> tuple[dict, float]:
    run_dir = out / f"{Path(profile).stem}-s{seed}-n{robots}"
    if not (run_dir / "report.json").is_file():
        t0 = time.monotonic()
        cmd = [sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", profile, "--seed", str(seed),
               "--robots", str(robots), "--rerun", "off", "--out", str(run_dir)]
        with open(out / f"{run_dir.name}.log", "w") as log:
            if subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode:
                raise SystemExit(f"{run_dir.name}: devlearn failed; see {out / (run_dir.name + '.log')}")
        (run_dir / "bench-wall.json").write_text(json.dumps({"wall_s": time.monotonic() - t0}))
    report = json.loads((run_dir / "report.json").read_text())
    return report, json.loads((run_dir / "bench-wall.json").read_text())["wall_s"]


def row(profile: str, robots: int, report: dict, wall: float, base: float) -> list:
    stages = {s["constraint"]: s for s in report["stages"]}
    rates = [f"{stages[c]['tries'] / stages[c]['wall_s']:.2f}" if stages[c].get("tries") else "-"
             for c in COLLECTING]
    ev = report["evaluation"] or {}
    return [profile, robots, f"{wall:.0f}", f"{wall / base:.2f}", *rates,
            "yes" if all(s["saturated"] for s in report["stages"]) else "no",
            f"{report['networks']['R1']['test_error']:.4f}", f"{report['networks']['R2']['test_error']:.4f}",
            " / ".join(f"{g['successes']}/{g['trials']}" for g in ev.values())]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profiles", nargs="+", default=["quick"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=Path("runs/bench-fleet"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, verdicts = [], []
    for profile in args.profiles:
        base = None
        for n in sorted(set(args.robots) | {1}):
            report, wall = run(profile, args.seed, n, args.out)
            base = base or wall
            rows.append(row(profile, n, report, wall, base))
            if n == 2:
                ratio = wall / base
                verdicts.append([profile, f"<= {TARGET}", f"{ratio:.2f}",
                                 "met" if ratio <= TARGET else f"NOT met (by {ratio - TARGET:.2f})"])
    body = "\n\n".join([
        f"Seed {args.seed}, `--rerun off`; the runs one after the other on this machine, each alone. Tries per "
        "second: a collecting stage's tries (every body's) over its wall time.",
        table(["profile", "robots", "wall s", "x N = 1", *(f"{v} tries/s" for v in COLLECTING.values()),
               "all saturated", "R1 test", "R2 test", "evaluation"], rows),
        table(["profile", "target: N = 2 wall / N = 1", "measured", "verdict"], verdicts) if verdicts else ""])
    print(body)
    print(publish("fleet", "One learner, many bodies: --robots N", body))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
