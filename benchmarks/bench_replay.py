"""What one `devlearn replay` costs, this checkout beside an older commit, and whether both still
learn the kept run's bits.

    python -m benchmarks.bench_replay docs/results/campaign/paper/runs/developmental-s0 ... [--base REV] [-n 3]

Each kept run is replayed with its own profile by both checkouts in turn (old, new, new without its
figures, as an experiment's replays run; then again), so the machine's load drifts onto all alike;
the CPU seconds are the finished child's own accounting, and the ratios are taken turn by turn.
Every replay's stages, networks and Fig. 9 comparison must equal the kept run's: a faster replay
that learns other bits would make every study of a campaign describe other code. Writes docs/results/replay-cost.md.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.bench_speed import old_checkout
from benchmarks.rerun_campaign import computed
from benchmarks.results import ROOT, publish, table
from devlearn.app.run import first_difference
from devlearn.runs.provenance import git_commit

NAME = "replay-cost"


def learned(report: dict) -> dict:
    """What a replay computes of a run: stages 3-5, the networks, Fig. 9's comparison."""
    return computed({"stages": report["stages"][2:], "networks": report["networks"],
                     "comparison": report["comparison"]})


def replay_cpu(code: Path, run: Path, out: Path, *flags: str) -> tuple[float, dict]:
    """CPU seconds of one replay by the checkout ``code``, and its report."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, "-m", "devlearn", "replay", str(run.resolve()), "--out", str(out), *flags],
                          cwd=code, env=dict(os.environ, PYTHONPATH=str(code)), capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise SystemExit(f"{run}: replay at {code} failed: {done.stderr.strip().splitlines()[-1:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, json.loads((out / "report.json").read_text())


def ratio(new: list[float], old: list[float]) -> str:
    """Median (min-max) of the turns' ratios."""
    r = [a / b for a, b in zip(new, old, strict=True)]
    return f"{statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="kept, finished run folders")
    ap.add_argument("--base", default="46d877d", help="the older commit (default: the last before the "
                                                      "epoch's activations were computed once)")
    ap.add_argument("-n", type=int, default=3, help="turns per run")
    args = ap.parse_args(argv)
    rows, all_same = [], True
    with tempfile.TemporaryDirectory(prefix="devlearn-bench-replay-") as tmp:
        base = old_checkout(args.base, Path(tmp))
        try:
            sides = {"old": (base,), "new": (ROOT,), "bare": (ROOT, "--no-figures")}
            for k, run in enumerate(args.runs):
                kept = learned(json.loads((run / "report.json").read_text()))
                cpu: dict[str, list[float]] = {side: [] for side in sides}
                same = dict.fromkeys(sides, True)
                for i in range(args.n):
                    for side, (code, *flags) in sides.items():
                        seconds, report = replay_cpu(code, run, Path(tmp) / f"{k}-{run.name}-{side}-{i}", *flags)
                        cpu[side].append(seconds)
                        same[side] &= first_difference(kept, learned(report)) is None
                all_same &= all(same.values())

                rows.append([f"`{run}`", *(f"{statistics.median(cpu[side]):.1f}" for side in sides),
                             ratio(cpu["new"], cpu["old"]), ratio(cpu["bare"], cpu["old"]),
                             *("yes" if same[side] else "**no**" for side in sides)])
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], capture_output=True)
    here = git_commit(ROOT) or "this checkout"
    body = "\n".join([
        f"Each run replayed with its own profile {args.n} times by `{args.base}`, by `{here}` and by `{here}` with "
        "`--no-figures` (as `devlearn experiment replay` runs it), in turn. CPU seconds are the whole process's "
        "(start-up, K-means and the copy of the pools included), medians; a ratio is the median of the turns' "
        "ratios (range in brackets). \"Learns the run's bits\": every replay's stages 3-5, networks and Fig. 9 "
        "comparison equal the kept run's, field by field.", "",
        table(["run", f"CPU s at {args.base}", f"at {here}", f"at {here}, no figures", f"{here} / {args.base}",
               f"no figures / {args.base}", f"{args.base} learns the run's bits", f"{here}", f"{here}, no figures"],
              rows)])
    print(f"wrote {publish(NAME, 'What a replay costs', body)}")
    return 0 if all_same else 1


if __name__ == "__main__":
    raise SystemExit(main())
