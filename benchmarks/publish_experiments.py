"""Publish finished experiments under docs/: each one's report (results.md, results.json, figures/,
as `devlearn experiment report` wrote them) is copied to docs/results/experiments/<name>/, and one
section of docs/results.md summarises them: the main metrics of each curriculum, Fig. 9's claims
with n and the optimiser each profile trains R1 with, and the wall time of a full spec on a cluster
of C CPUs, estimated from the measured per-run cost.

    devlearn experiment report runs/default-5 && devlearn experiment report runs/paper-4
    python -m benchmarks.publish_experiments runs/default-5 runs/paper-4 --estimate paper --cpus 64

The estimate: each finished run's CPU seconds (report.json ``cpu_s``; for reports older than it, the
wall time times the machine's CPUs / runs at once, an upper bound) is its cost on one CPU; the full
spec's runs, each at its curriculum's mean cost, are scheduled longest first onto C CPUs; the makespan is divided by the
efficiency local Ray measured against one run after another (docs/results/experiments-speedup.md).
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import re
import shutil
import statistics
from pathlib import Path

from benchmarks.results import SECTIONS, publish, table
from devlearn.experiments.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]


TARGET = SECTIONS / "experiments"
SPEEDUP = SECTIONS / "experiments-speedup.md"
METRICS = [("near_body_test_error", "R1 near-body test error"),
           ("fig9_developmental_final", "Fig. 9 R1, developmental"),
           ("fig9_direct_final", "Fig. 9 R1, direct on the same pool"),
           ("reach_tries", "arm tries (hand-eye + near-body)"), ("epochs_near_body", "near-body epochs"),
           ("mobile_test_error", "R2 test error"), ("grasp_near_body", "grasps near the body"),
           ("grasp_mobile", "grasps after driving"), ("wall_s", "wall s per run")]


def cell(s: dict, metric: str) -> str:
    if not s or s.get("mean") is None:
        return "-"
    if metric.startswith("grasp"):
        return f"{s['mean']:.1%} ± {s['std']:.1%} [{s['n']}]"
    digits = 0 if metric.startswith(("epochs", "reach", "wall")) else 4
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} [{s['n']}]"


def copy_report(folder: Path) -> tuple[dict, Path]:
    result = json.loads((folder / "results.json").read_text())
    dest = TARGET / result["name"]
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "figures").mkdir(parents=True)
    for name in ("results.md", "results.json"):
        shutil.copy2(folder / name, dest / name)
    for figure in result["figures"]:
        shutil.copy2(folder / figure, dest / figure)
    return result, dest


def optimiser(folder: Path) -> str:
    """R1's optimiser in this experiment's runs (read from a run's resolved profile)."""
    found = {json.loads(c.read_text())["learner"]["r1"]["optimizer"] for c in (folder / "runs").glob("*/config.json")}
    return "/".join(sorted(found))


def summary(folder: Path, result: dict, dest: Path) -> str:
    e, r = result["engine"] or {}, result["runs"]
    heads = [g["curriculum"] for g in result["groups"]]
    rows = [[label, *(cell(g["metrics"].get(m), m) for g in result["groups"])] for m, label in METRICS]
    claims = [[c["claim"].split(":")[0], c["ours"], c["n"],
               {True: "yes", False: "no", None: "undecided"}[c["holds"]]] for c in result["claims"]]
    rel = dest.relative_to(SECTIONS)
    return "\n".join([
        f"### {result['name']}: profile `{result['groups'][0]['profile']}`, R1 optimiser `{optimiser(folder)}`", "",
        f"{r['finished']} of {r['total']} runs finished, {r['failed']} failed; {e.get('name')} {e.get('version')}, "
        f"{e.get('nodes')} node(s), {e.get('cpus')} CPUs, {e.get('slots', '-')} runs at once. "
        f"Report: [{rel}/results.md]({rel}/results.md), stamped {result['stamp']['commit']}, "
        f"{result['stamp']['date']}.",
        "", table(["metric", *heads], rows), "",
        "Wall times are of runs sharing the CPUs with each other and with other work: not a speed figure.", "",
        table(["claim", "ours", "n", "holds"], claims), "",
        " ".join(f"![{Path(f).stem}]({rel}/{f})" for f in result["figures"] if Path(f).stem in ("fig9", "fig4")), ""])


def measured_efficiency() -> float:
    m = re.search(r"Speed-up ([0-9.]+)x", SPEEDUP.read_text()) if SPEEDUP.is_file() else None
    if not m:
        raise SystemExit(f"{SPEEDUP}: no measured speed-up (run benchmarks/bench_experiments.py first)")
    return float(m.group(1)) / 2  # measured with 2 workers on 2 CPUs


def one_cpu_costs(folder: Path, machine_cpus: int) -> dict[str, list[float]]:
    meta = json.loads((folder / "experiment.json").read_text())
    share = min(1.0, machine_cpus / meta["engine"]["slots"])
    attempts = json.loads((folder / "attempts.json").read_text())
    curricula = {j["id"]: j["curriculum"] for j in meta["runs"]}
    costs: dict[str, list[float]] = {}
    for run_id, a in attempts.items():
        report = folder / "runs" / run_id / "report.json"
        if a["result"] == "finished" and report.is_file():
            cpu_s = json.loads(report.read_text()).get("cpu_s")  # reports before cpu_s: the wall bound
            costs.setdefault(curricula[run_id], []).append(cpu_s if cpu_s else a["wall_s"] * share)
    return costs


def makespan(durations: list[float], cpus: int) -> float:
    """Longest first onto the least loaded CPU."""
    loads = [0.0] * cpus
    for d in sorted(durations, reverse=True):
        heapq.heapreplace(loads, loads[0] + d)
    return max(loads)


def estimate(folder: Path, spec_name: str, cpus: int, machine_cpus: int) -> str:
    costs = one_cpu_costs(folder, machine_cpus)
    if not costs:
        raise SystemExit(f"{folder}: no finished run to take a cost from")
    runs = load_spec(spec_name).runs
    mean = {c: statistics.mean(v) for c, v in costs.items()}
    # A curriculum with no finished run costs as the dearest measured one (an upper bound: a direct
    # run skips the hand-eye stage).
    missing = sorted({r.curriculum for r in runs} - set(mean))
    mean.update({c: max(mean.values()) for c in missing})
    total = sum(mean[r.curriculum] for r in runs)
    efficiency = measured_efficiency()
    span = makespan([mean[r.curriculum] for r in runs], cpus) / efficiency
    rows = [[c, len(v), f"{statistics.mean(v) / 60:.1f}", f"{min(v) / 60:.1f}-{max(v) / 60:.1f}"]
            for c, v in sorted(costs.items())]
    return "\n".join([
        f"### Estimate: `{spec_name}` ({len(runs)} runs) on a {cpus}-CPU Ray cluster", "",
        f"Per-run cost on one CPU, from {folder.name}'s runs (their CPU seconds, or for reports without "
        f"them wall time x {machine_cpus} CPUs / "
        f"{json.loads((folder / 'experiment.json').read_text())['engine']['slots']} runs at once, an upper bound"
        + (f"; no {', '.join(missing)} run finished, so each costs as the dearest measured" if missing else "")
        + "):", "",
        table(["curriculum", "runs", "mean min", "range min"], rows), "",
        f"{total / 3600:.1f} CPU-hours in all; on one CPU {total / 3600:.1f} h. Scheduled longest first onto "
        f"{cpus} CPUs and divided by the efficiency local Ray measured ({efficiency:.3f}, from the speed-up "
        f"section): **about {span / 60:.0f} min** (an estimate, not a measurement: network transfers of the "
        f"run folders and node start-up are not in it).", ""])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="experiment folders, each with results.json")
    ap.add_argument("--estimate", metavar="SPEC", help="estimate this spec's wall time on a cluster, from the "
                                                       "last folder whose profile it uses")
    ap.add_argument("--cpus", type=int, default=64, help="the cluster's CPUs (default 64)")
    ap.add_argument("--machine-cpus", type=int, default=os.cpu_count() or 1,
                    help="CPUs of the machine the experiments ran on (default: this one's)")
    args = ap.parse_args(argv)
    parts = []
    for folder in args.folders:
        if not (folder / "results.json").is_file():
            raise SystemExit(f"{folder}: no results.json (run devlearn experiment report {folder})")
        result, dest = copy_report(folder)
        parts.append(summary(folder, result, dest))
    if args.estimate:
        profile = load_spec(args.estimate).profile
        source = [f for f in args.folders
                  if json.loads((f / "results.json").read_text())["groups"][0]["profile"] == profile]
        if not source:
            raise SystemExit(f"--estimate {args.estimate}: none of the folders ran its profile {profile!r}")
        parts.append(estimate(source[-1], args.estimate, args.cpus, args.machine_cpus))
    path = publish("experiments-paper", "Experiments: the paper's claims over many runs", "\n".join(parts))
    print(f"wrote {path} and {TARGET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
