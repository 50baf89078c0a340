"""One learner, many bodies (issue 26): the same run with --robots 1 and with more, published to
docs/results/fleet.md.

    python -m benchmarks.bench_fleet [--time quick default] [--seeds 10] [--robots 2 4] [--jobs 2] [--out DIR]

Four parts, in this order:
1. **Wall time.** Seed 0 of each ``--time`` profile with N = 1 and every N of ``--robots``, one after
   the other, each alone on this machine: the ratio to N = 1 (a ratio measured minutes apart, not a
   speed), and the collecting stages' tries per second (every body's tries over the stage's wall
   time). The target: N = 2 in at most 0.6x the wall time of N = 1.
2. **Scaling on a cluster.** Quick seed 0 with N = 2 on a 2-node Ray cluster of one CPU each, started
   here on loopback (``ray.cluster_utils.Cluster``); the driver joins it by ``--address``.
3. **Killed and resumed.** Quick seed 0 with N = 2, terminated in stage 4's rounds, resumed: every
   stage saturated, and the same networks and games as the uninterrupted run.
4. **The learned skills.** Quick seeds 0..K-1 for N = 1 and every N (``--jobs`` runs at once): every
   stage saturated, evaluation >= 95 % in both games, and R1/R2 test errors within one standard
   deviation (over the seeds, N = 1) of N = 1's mean.

Run folders are kept under ``--out``: a run whose report exists is not run again (so the skills
table's runs, which need no idle machine, can be made first with ``--time`` alone and no profile).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.results import publish, table

COLLECTING = {"shoulder_elbow": "hand-eye", "wrist_gripper": "near-body", "wheel": "walks"}
WALL_TARGET = 0.6
EVAL_TARGET = 0.95


def devlearn_cmd(profile: str, seed: int, robots: int, run_dir: Path, address: str | None = None) -> list[str]:
    return [sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", profile, "--seed", str(seed),
            "--robots", str(robots), "--rerun", "off", "--out", str(run_dir),
            *(["--address", address] if address else [])]


def run(out: Path, profile: str, seed: int, robots: int, address: str | None = None,
        tag: str = "") -> tuple[dict, float]:
    """The run's report and wall time (the whole process's), run now unless its folder has a report."""
    run_dir = out / f"{profile}-s{seed}-n{robots}{tag}"
    if not (run_dir / "report.json").is_file():
        t0 = time.monotonic()
        cmd = devlearn_cmd(profile, seed, robots, run_dir, address)
        with open(out / f"{run_dir.name}.log", "w") as log:
            if subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode:
                raise SystemExit(f"{run_dir.name}: devlearn failed; see {out / (run_dir.name + '.log')}")
        (run_dir / "bench-wall.json").write_text(json.dumps({"wall_s": time.monotonic() - t0}))
    report = json.loads((run_dir / "report.json").read_text())
    return report, json.loads((run_dir / "bench-wall.json").read_text())["wall_s"]


def rates(report: dict) -> list[float | None]:
    """Tries per second of each collecting stage (every body's tries over the stage's wall time)."""
    stages = {s["constraint"]: s for s in report["stages"]}
    return [stages[c]["tries"] / stages[c]["wall_s"] if stages.get(c, {}).get("tries") else None for c in COLLECTING]


def fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def saturated(report: dict) -> bool:
    return all(s["saturated"] for s in report["stages"] if s["G_final"] is not None)


def held(report: dict) -> tuple[int, int, int, int]:
    ev = report["evaluation"]
    return (ev["near_body"]["successes"], ev["near_body"]["trials"], ev["mobile"]["successes"],
            ev["mobile"]["trials"])


def wall_part(out: Path, profiles: list[str], robots: list[int]) -> tuple[str, list[list], dict]:
    rows, verdicts, base_rates = [], [], {}
    for profile in profiles:
        base = None
        for n in [1, *robots]:
            report, wall = run(out, profile, 0, n, tag="-timed")
            base = base or wall
            r = rates(report)
            if n == 1:
                base_rates[profile] = r
            gain = [fmt(x / b) if x and b else "-" for x, b in zip(r, base_rates[profile], strict=True)]
            rows.append([profile, n, f"{wall:.0f}", f"{wall / base:.2f}",
                         *(f"{fmt(x)} ({g}x)" for x, g in zip(r, gain, strict=True)),
                         "yes" if saturated(report) else "no"])
            if n == 2:
                ratio = wall / base
                verdicts.append([f"{profile} seed 0: N = 2 wall / N = 1 <= {WALL_TARGET}", f"{ratio:.2f}",
                                 "met" if ratio <= WALL_TARGET else f"NOT met (by {ratio - WALL_TARGET:.2f})"])
    text = table(["profile", "robots", "wall s", "x N = 1", *(f"{v} tries/s (x N = 1)" for v in COLLECTING.values()),
                  "all saturated"], rows) if rows else ""
    return text, verdicts, base_rates


def cluster_part(out: Path, base_rates: dict) -> str:
    """Quick seed 0, N = 2, on a 2-node loopback cluster of one CPU per node."""
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        report, wall = run(out, "quick", 0, 2, cluster.address, tag="-cluster")
    finally:
        cluster.shutdown()
    local, _ = run(out, "quick", 0, 2, tag="-timed")
    same = "yes" if report["networks"] == local["networks"] else "NO"
    r = rates(report)
    return table(["run", "wall s", *(f"{v} tries/s (x N = 1)" for v in COLLECTING.values()),
                  "the same networks as N = 2 on one local Ray"],
                 [["quick seed 0, N = 2, 2-node cluster", f"{wall:.0f}",
                   *(f"{fmt(x)} ({fmt(x / b) if x and b else '-'}x)" for x, b in zip(r, base_rates["quick"],
                                                                                   strict=True)), same]])


def resume_part(out: Path) -> tuple[str, list[list]]:
    """Quick seed 0 with N = 2, terminated (SIGTERM) in stage 4's rounds and resumed, against the
    same run uninterrupted."""
    run_dir = out / "quick-s0-n2-killed"
    if not (run_dir / "report.json").is_file():
        shutil.rmtree(run_dir, ignore_errors=True)
        with open(out / "quick-s0-n2-killed.log", "w") as log:
            proc = subprocess.Popen(devlearn_cmd("quick", 0, 2, run_dir), stdout=log, stderr=subprocess.STDOUT)
            manifest = run_dir / "checkpoint.json"
            while not (manifest.is_file() and json.loads(manifest.read_text())["stage"] >= 2):
                if proc.poll() is not None:
                    raise SystemExit(f"{run_dir.name}: ended before stage 3's checkpoint; see {log.name}")
                time.sleep(0.5)
            time.sleep(10.0)  # into stage 4's rounds
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=120)
            stopped = json.loads(manifest.read_text())["stage"]
            resumed = subprocess.run([sys.executable, "-m", "devlearn", "--resume", str(run_dir), "--rerun", "off"],
                                     stdout=log, stderr=subprocess.STDOUT)
        if resumed.returncode:
            raise SystemExit(f"{run_dir.name}: the resumed run failed; see {out / 'quick-s0-n2-killed.log'}")
        (run_dir / "bench-killed.json").write_text(json.dumps({"stopped_after_stage": stopped + 1}))
    report = json.loads((run_dir / "report.json").read_text())
    stopped = json.loads((run_dir / "bench-killed.json").read_text())["stopped_after_stage"]
    whole, _ = run(out, "quick", 0, 2, tag="-timed")
    same = report["networks"] == whole["networks"] and report["evaluation"] == whole["evaluation"]
    text = table(["run", "killed after stage", "resumed at stage", "all saturated", "R1 test", "R2 test",
                  "the same networks and games as uninterrupted"],
                 [["quick seed 0, N = 2, SIGTERM in stage 4, --resume", stopped, report["resumed_at_stage"],
                   "yes" if saturated(report) else "no", f"{report['networks']['R1']['test_error']:.4f}",
                   f"{report['networks']['R2']['test_error']:.4f}", "yes" if same else "NO"]])
    return text, [["kill in a round, then --resume: every stage saturated, as uninterrupted",
                   f"saturated: {'yes' if saturated(report) else 'no'}, same: {'yes' if same else 'no'}",
                   "met" if saturated(report) and same else "NOT met"]]


def skills_part(out: Path, seeds: int, robots: list[int], jobs: int) -> tuple[str, list[list]]:
    cells = [(s, n) for n in [1, *robots] for s in range(seeds)]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        reports = dict(zip(cells, pool.map(lambda c: run(out, "quick", c[0], c[1])[0], cells), strict=True))
    rows, verdicts, one = [], [], None
    for n in [1, *robots]:
        got = [reports[(s, n)] for s in range(seeds)]
        r1 = np.array([g["networks"]["R1"]["test_error"] for g in got])
        r2 = np.array([g["networks"]["R2"]["test_error"] for g in got])
        h = np.sum([held(g) for g in got], axis=0)
        sat = sum(saturated(g) for g in got)
        one = one or (r1.mean(), r1.std(ddof=1), r2.mean(), r2.std(ddof=1))
        rows.append([n, f"{sat}/{seeds}", f"{h[0]}/{h[1]} ({h[0] / h[1]:.0%})", f"{h[2]}/{h[3]} ({h[2] / h[3]:.0%})",
                     f"{r1.mean():.4f} ± {r1.std(ddof=1):.4f}", f"{r2.mean():.4f} ± {r2.std(ddof=1):.4f}"])
        if n == 1:
            continue
        checks = [("every stage saturated", sat == seeds, f"{sat}/{seeds}"),
                  ("evaluation near-body >= 95 %", h[0] >= EVAL_TARGET * h[1], f"{h[0] / h[1]:.1%}"),
                  ("evaluation mobile >= 95 %", h[2] >= EVAL_TARGET * h[3], f"{h[2] / h[3]:.1%}"),
                  ("R1 mean within 1 std of N = 1's", abs(r1.mean() - one[0]) <= one[1],
                   f"{r1.mean() - one[0]:+.4f} (std {one[1]:.4f})"),
                  ("R2 mean within 1 std of N = 1's", abs(r2.mean() - one[2]) <= one[3],
                   f"{r2.mean() - one[2]:+.4f} (std {one[3]:.4f})")]
        verdicts += [[f"quick seeds 0-{seeds - 1}, N = {n}: {what}", measured, "met" if ok else "NOT met"]
                     for what, ok, measured in checks]
    text = table(["robots", "all saturated", "evaluation near-body", "evaluation mobile", "R1 test (mean ± std)",
                  "R2 test (mean ± std)"], rows)
    return text, verdicts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", nargs="*", default=["quick", "default"],
                    help="profiles timed on seed 0 (none: the skills table alone)")
    ap.add_argument("--seeds", type=int, default=10, help="quick seeds for the skills table")
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 4])
    ap.add_argument("--jobs", type=int, default=2, help="runs at once for the skills table")
    ap.add_argument("--no-cluster", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("runs/bench-fleet"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    robots = sorted(set(args.robots) - {1})
    walls, verdicts, base_rates = wall_part(args.out, args.time, robots)
    cluster = None if args.no_cluster or "quick" not in args.time else cluster_part(args.out, base_rates)
    resume, resume_verdicts = resume_part(args.out) if "quick" in args.time else ("", [])
    skills, skill_verdicts = skills_part(args.out, args.seeds, robots, args.jobs)
    cpus = os.cpu_count() or 1
    made: dict[str, list[str]] = {}  # commit -> the runs made there
    for config in sorted(args.out.glob("*/config.json")):
        made.setdefault(json.loads(config.read_text())["devlearn"]["commit"], []).append(config.parent.name)
    body = "\n\n".join(part for part in [
        "The runs' commits: " + "; ".join(f"{c}: {', '.join(runs)}" for c, runs in sorted(made.items())) + ".",
        "### Wall time and tries per second" if walls else "",
        f"Seed 0, `--rerun off`; each run alone on this {cpus}-core machine, one after the other. Tries per "
        "second: a collecting stage's tries (every body's) over its wall time; in brackets, against N = 1."
        if walls else "",
        walls,
        "### On a 2-node Ray cluster" if cluster else "",
        "Two Ray nodes of one CPU each on this machine (loopback), the driver joined by `--address`: the "
        "bodies' actors go where Ray places them, the samples are merged in robot order as on one machine."
        if cluster else "",
        cluster or "",
        "### Killed in a round and resumed" if resume else "",
        resume,
        "### The learned skills",
        f"Quick seeds 0-{args.seeds - 1}, {args.jobs} runs at once.",
        skills,
        "### Targets",
        table(["target", "measured", "verdict"], verdicts + resume_verdicts + skill_verdicts),
        "### Projection (not measured)",
        f"A body needs a CPU of its own; on this {cpus}-core machine N > {cpus} only shares the cores. On a "
        "machine of C free cores the collecting stages' tries per second would grow at most C-fold over "
        "N = 1 (the measured gain at N = 2 above, per added body, is the efficiency to expect), and a run's "
        "wall time would fall towards what is left: stages 1-2, the learning epochs and the driver's merging, "
        "which the fleet does not share out. This is a projection from the figures above, not a measurement "
        "on a 16-core machine.",
    ] if part)
    print(body)
    print(publish("fleet", "One learner, many bodies: --robots N", body))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
