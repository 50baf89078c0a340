"""The learner's targets over several seeds: runs `devlearn` once per seed and tabulates report.json.

    python -m benchmarks.bench_learner --profile default --seeds 0 1 2 3 4 --jobs 2 --out runs/bench

Each seed is a whole run (curriculum and evaluation) in its own process, ``--jobs`` at a time; a run
folder that already holds a report is read, not run again, so an interrupted benchmark continues.
Prints per seed and as mean +- std: hand-eye error at epoch 100 (or its last epoch), near-body R1
test error on the run's own held-out samples and on 512 samples it never saw (from the near-body pool
the next seed's run collected: the same distribution, other toys), whether each stage saturated, the
evaluation success rates and the run's wall time, beside the targets of the learner issue; writes the
same as ``summary-PROFILE.json`` and publishes the table to docs/results/learner-PROFILE.md.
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
from devlearn.learning.rbf import RBFNetwork

CROSS_SAMPLES = 512
TARGETS = {"hand_eye_at_100": ("<", 0.05), "near_body_error_512": ("<=", 0.03), "near_body_success": (">=", 0.95),
           "mobile_success": (">=", 0.90)}
WALL_TARGET_S = {"quick": 60.0, "default": 600.0}


def run_seed(profile: str, seed: int, out: Path) -> Path:
    run_dir = out / f"{profile}-s{seed}"
    if (run_dir / "report.json").is_file():
        return run_dir
    cmd = [sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", profile, "--seed", str(seed),
           "--out", str(run_dir), "--rerun", "off"]
    with open(out / f"{profile}-s{seed}.log", "w") as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode
    if rc != 0:
        raise SystemExit(f"seed {seed}: devlearn exited {rc}; see {out / f'{profile}-s{seed}.log'}")
    return run_dir


def figures(report: dict) -> dict:
    stages = {s["constraint"]: s for s in report["stages"]}
    hand_eye = stages["shoulder_elbow"]["G"]
    return {
        "hand_eye_at_100": hand_eye[min(99, len(hand_eye) - 1)],
        "near_body_error": report["networks"]["R1"]["test_error"],
        "mobile_error": report["networks"]["R2"]["test_error"],
        "near_body_test_samples": report["networks"]["R1"]["test_samples"],
        "all_saturated": all(s["saturated"] for s in report["stages"]),
        "unsaturated": [s["constraint"] for s in report["stages"] if not s["saturated"]],
        "near_body_success": report["evaluation"]["near_body"]["success_rate"],
        "near_body_trials": report["evaluation"]["near_body"]["trials"],
        "mobile_success": report["evaluation"]["mobile"]["success_rate"],
        "mobile_trials": report["evaluation"]["mobile"]["trials"],
        "wall_s": report["wall_s"],
        **({"cpu_s": report["cpu_s"]} if report.get("cpu_s") else {}),
    }


def cross_error(run_dir: Path, other_dir: Path) -> float:
    """Mean absolute error of this run's R1 on samples of another run's near-body pool."""
    net = RBFNetwork.load(run_dir / "networks" / "R1.npz")
    pool = np.load(other_dir / "pools" / "near_body.npz")
    return net.mae(pool["inputs"][:CROSS_SAMPLES], pool["outputs"][:CROSS_SAMPLES])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/bench"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(args.jobs) as pool:
        dirs = list(pool.map(lambda s: run_seed(args.profile, s, args.out), args.seeds))
    reports = [json.loads((d / "report.json").read_text()) for d in dirs]
    rows = {seed: figures(r) for seed, r in zip(args.seeds, reports, strict=True)}
    if len(dirs) > 1:
        for k, (seed, d) in enumerate(zip(args.seeds, dirs, strict=True)):
            rows[seed]["near_body_error_512"] = cross_error(d, dirs[(k + 1) % len(dirs)])
    keys = ("hand_eye_at_100", "near_body_error", "near_body_error_512", "mobile_error", "near_body_success",
            "mobile_success", "wall_s", "cpu_s")
    keys = tuple(k for k in keys if all(k in r for r in rows.values()))
    summary = {}
    for k in keys:
        v = np.array([r[k] for r in rows.values()])
        summary[k] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0}
    lines = [(seed, *(f"{r[k]:.4f}" for k in keys), ", ".join(r["unsaturated"]) or "-") for seed, r in rows.items()]
    lines.append(("mean +- std", *(f"{summary[k]['mean']:.4f} +- {summary[k]['std']:.4f}" for k in keys), ""))
    verdicts = []
    for k, (op, target) in TARGETS.items():
        if k in summary:
            m = summary[k]["mean"]
            met = m < target if op == "<" else m <= target if op == "<=" else m >= target
            verdicts.append((k, f"{op} {target}", f"{m:.4f}", "met" if met else "NOT met"))
    if args.profile in WALL_TARGET_S:
        m = summary["wall_s"]["mean"]
        verdicts.append(("wall_s", f"<= {WALL_TARGET_S[args.profile]:.0f}", f"{m:.0f}",
                         "met" if m <= WALL_TARGET_S[args.profile] else "NOT met"))
    body = "\n\n".join([
        f"`{args.profile}` profile, seeds {', '.join(map(str, args.seeds))}, {args.jobs} runs at a time, "
        "`--rerun off`. near_body_error_512: each run's R1 on 512 samples of the next seed's near-body pool; "
        "mobile_error: R2's test error. The runs were made at commit "
        + ", ".join(sorted({str((r.get("devlearn") or {}).get("commit")) for r in reports})) + ".",
        table(("seed", *keys, "unsaturated"), lines),
        table(("target", "rule", "mean", "verdict"), verdicts)])
    print(body)
    publish(f"learner-{args.profile}", f"The learner over seeds, `{args.profile}` profile", body)
    (args.out / f"summary-{args.profile}.json").write_text(json.dumps({"seeds": rows, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
