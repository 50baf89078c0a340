"""Whether kept campaign runs still describe today's code: each named run made again on this checkout,
from its own config.json (as `devlearn experiment run` makes it), and its report compared with the
kept one, field by field, wall and CPU times and provenance aside.

    python -m benchmarks.rerun_campaign docs/results/campaign/default/runs/developmental-s2 ...

Writes docs/results/campaign-rerun.md. A campaign is made at one commit (an experiment folder refuses
other code); this is how the page of claims can say that its runs are no older than the learner
code they describe.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.results import publish, table
from devlearn.app.run import first_difference
from devlearn.experiments.task import devlearn_argv, profile_toml

NAME = "campaign-rerun"
# Fields that say when, where and on what code a run was made, not what it computed.
NOT_COMPUTED = {"wall_s", "cpu_s", "devlearn", "resumed_at_stage"}


def computed(x):
    """A report without the fields of NOT_COMPUTED, at any depth."""
    if isinstance(x, dict):
        return {k: computed(v) for k, v in x.items() if k not in NOT_COMPUTED}
    if isinstance(x, list):
        return [computed(v) for v in x]
    return x


def rerun(run: Path, work: Path) -> tuple[dict, float]:
    """The run made again here from its config.json; its report and wall time."""
    config = json.loads((run / "config.json").read_text())
    work.mkdir(parents=True, exist_ok=True)
    profile = work / f"{config['learner']['profile']}.toml"
    profile.write_text(profile_toml(config["learner"]))
    job = {"backend": config["backend"], "seed": config["seed"], "curriculum": config["curriculum"],
           "record": False, "robots": 1}
    out = work / run.name
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "devlearn", *devlearn_argv(job, out, profile, False)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode:
        raise SystemExit(f"{run}: the rerun failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads((out / "report.json").read_text()), time.monotonic() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="kept run folders (config.json and report.json)")
    args = ap.parse_args(argv)
    rows, same = [], 0
    with tempfile.TemporaryDirectory(prefix="devlearn-rerun-") as tmp:
        for run in args.runs:
            kept = json.loads((run / "report.json").read_text())
            again, wall = rerun(run, Path(tmp))
            diff = first_difference(computed(kept), computed(again))
            same += diff is None
            rows.append([f"`{run}`", kept["devlearn"]["commit"], again["devlearn"]["commit"],
                         f"{kept['networks']['R1']['test_error']:.6f} / {again['networks']['R1']['test_error']:.6f}",
                         "yes" if diff is None else "no", diff or "-", f"{wall:.0f}"])
    body = "\n".join([
        f"Each kept run made again on this checkout from its own config.json; **{same} of {len(rows)}** "
        "report the same, field by field (every curve, network, pool size, try count and grasp), wall and CPU "
        "times and provenance aside.", "",
        table(["run", "made at", "made again at", "R1 test error (kept / again)", "identical", "first difference",
               "wall s"], rows)])
    print(f"wrote {publish(NAME, 'Kept campaign runs made again on today’s code', body)}")
    return 0 if same == len(rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
