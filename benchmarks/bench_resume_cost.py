"""What whole-world checkpoints cost learning: the same seeds on this tree and on an earlier commit.

    python -m benchmarks.bench_resume_cost --baseline REV [--profile quick] [--seeds 0 1 ... 9] [--jobs 2]

Since every checkpoint saves the whole world and the run goes on from the world it saved (so that
a resumed run is the uninterrupted one), a run rebuilds its physics scene after every stage. That
clears PyBullet's contact caches and nothing else; this measures whether it changes what the robot
learns: each seed runs on this tree and on ``REV`` (a git worktree of it, the commit before), and
the R1 and R2 test errors are compared pairwise (SciPy's paired t-test). Publishes
docs/results/resume-cost.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from scipy import stats

from benchmarks.results import ROOT, publish, table


def run(tree: Path, profile: str, seed: int, out: Path) -> dict:
    """One whole run on the code of ``tree``; its report."""
    cmd = [sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", profile, "--seed", str(seed),
           "--out", str(out), "--rerun", "off"]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{tree.name} seed {seed} failed (exit {done.returncode}): {done.stderr.strip()[-400:]}")
    return json.loads((out / "report.json").read_text())


def figures(report: dict) -> dict:
    ev = report["evaluation"]
    return {"R1": report["networks"]["R1"]["test_error"], "R2": report["networks"]["R2"]["test_error"],
            "saturated": sum(s["saturated"] for s in report["stages"]),
            "near": ev["near_body"]["successes"], "mobile": ev["mobile"]["successes"],
            "trials": (ev["near_body"]["trials"], ev["mobile"]["trials"])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="the commit to compare with")
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    rev = subprocess.run(["git", "rev-parse", "--short=12", args.baseline], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="bench-resume-cost-") as tmp:
        base = Path(tmp) / f"baseline-{rev}"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), rev], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            jobs = [(tree, seed) for seed in args.seeds for tree in (ROOT, base)]
            with ThreadPoolExecutor(args.jobs) as pool:
                reports = list(pool.map(lambda job: run(job[0], args.profile, job[1],
                                                        Path(tmp) / f"{job[0].name}-s{job[1]}"), jobs))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, capture_output=True)
    now = [figures(r) for r in reports[0::2]]
    before = [figures(r) for r in reports[1::2]]
    rows = [(seed, f"{b['R1']:.4f}", f"{n['R1']:.4f}", f"{b['R2']:.4f}", f"{n['R2']:.4f}",
             f"{b['saturated']}/5", f"{n['saturated']}/5",
             f"{b['near']}/{b['trials'][0]}, {b['mobile']}/{b['trials'][1]}",
             f"{n['near']}/{n['trials'][0]}, {n['mobile']}/{n['trials'][1]}")
            for seed, b, n in zip(args.seeds, before, now, strict=True)]
    summary = []
    for key in ("R1", "R2"):
        b, n = np.array([f[key] for f in before]), np.array([f[key] for f in now])
        test = stats.ttest_rel(n, b) if len(b) > 1 else None
        summary.append((key, f"{b.mean():.4f} ± {b.std(ddof=1) if len(b) > 1 else 0:.4f}",
                        f"{n.mean():.4f} ± {n.std(ddof=1) if len(n) > 1 else 0:.4f}",
                        f"{(n - b).mean():+.4f}", f"{int((n < b).sum())} of {len(b)}",
                        "-" if test is None else f"{test.pvalue:.2f}"))
    body = (f"Profile `{args.profile}`, seeds {', '.join(map(str, args.seeds))}, {args.jobs} runs at a time: "
            f"before = commit `{rev}` (the run goes on through each stage boundary without a rebuild), "
            f"after = this tree (the world saved and restored at every boundary).\n\n"
            + table(["seed", "R1 before", "R1 after", "R2 before", "R2 after", "saturated before",
                     "saturated after", "eval before (near, mobile)", "eval after"], rows)
            + "\n\n" + table(["test error", f"before (mean ± std, n = {len(before)})", "after", "mean change",
                              "after lower on", "p (paired t-test)"], summary))
    publish("resume-cost", "What whole-world checkpoints cost learning", body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
