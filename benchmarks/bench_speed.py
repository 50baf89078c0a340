"""What a learner run costs the simulator, this commit beside an old one (issue 15), and the quick
profile over several seeds.

Run: python -m benchmarks.bench_speed [--base 1bc20bf] [--profile quick] [--seed 0] [--seeds 10 [--first-seed 10]]
(not a test; publishes docs/results/sim-cost.md and, with --seeds, docs/results/quick-seeds.md)

Side by side: the same run (profile, seed) of the old commit and of this one, started together so
the machine's load falls on both alike, each under benchmarks/sim_cost.py's counters. The wall time
is reported as a ratio; physics steps and renders per near-body try and per walk are counts, which
load does not change. The old commit is checked out into a temporary git worktree.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.results import publish, table
from devlearn.runs.provenance import git_commit

ROOT = Path(__file__).resolve().parents[1]


PROBE = ROOT / "benchmarks" / "sim_cost.py"


def sample_noise(pool: Path) -> float:
    """Near-body samples' residual from a smooth fit: mean absolute error of a least-squares quadratic
    from the normalised visual position to the normalised shoulder, elbow and wrist (the gripper is
    the same in every sample). 0.0058 at 8401473."""
    z = np.load(pool)
    X, Y = z["inputs"], z["outputs"][:, :3]
    F = np.column_stack([np.ones(len(X)), X] + [X[:, i] * X[:, j] for i in range(3) for j in range(i, 3)])
    W, *_ = np.linalg.lstsq(F, Y, rcond=None)
    return float(np.mean(np.abs(F @ W - Y)))


def start(code: Path, out: Path, profile: str, seed: int) -> subprocess.Popen:
    """One learner run of the checkout ``code`` under the counters, in the background."""
    env = dict(os.environ, PYTHONPATH=str(code))
    # The checkout's own robot config and profile, by path: an editable install maps the config
    # package onto one checkout's config/ whichever code runs.
    if not profile.endswith(".toml"):
        profile = str(code / "config" / "profiles" / f"{profile}.toml")
    cmd = [sys.executable, str(PROBE), str(out / "cost.json"), "--backend", "sim", "--config",
           str(code / "config" / "sim.toml"), "--profile", profile, "--seed", str(seed), "--rerun", "off",
           "--out", str(out / "run")]
    out.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(cmd, cwd=code, env=env, stdout=(out / "log.txt").open("w"), stderr=subprocess.STDOUT)


def result(out: Path) -> dict:
    """What one run cost and what it learned."""
    cost = json.loads((out / "cost.json").read_text())
    report = json.loads((out / "run" / "report.json").read_text())
    stages = {s["constraint"]: s for s in report["stages"]}
    near, mobile = stages["wrist_gripper"], stages["wheel"]
    ev = report["evaluation"]
    return {
        "wall_s": cost["wall_s"], "sim_s": cost["sim_s"], "exit": cost["exit"],
        "steps_near": cost.get("steps_per_near_body", float("nan")),
        "steps_walk": cost.get("steps_per_walk", float("nan")),
        "renders_near": cost.get("renders_per_near_body", float("nan")),
        "renders_walk": cost.get("renders_per_walk", float("nan")),
        "chassis": cost.get("chassis_per_near_body", {}),
        "near_tries": near.get("tries"), "near_samples": near.get("samples"),
        "walks": mobile.get("tries"), "walks_reached": mobile.get("samples"),
        "R1": report["networks"]["R1"]["test_error"], "R2": report["networks"]["R2"]["test_error"],
        "noise": sample_noise(out / "run" / "pools" / "near_body.npz"),
        "saturated": all(s["saturated"] for s in report["stages"]),
        "stages": [(s["ability"], s["epochs"], s["saturated"], s["G_final"]) for s in report["stages"]],
        "eval_near": (ev["near_body"]["successes"], ev["near_body"]["trials"]),
        "eval_mobile": (ev["mobile"]["successes"], ev["mobile"]["trials"]),
    }


def old_checkout(commit: str, where: Path) -> Path:
    path = where / f"base-{commit}"
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit], check=True,
                       capture_output=True)
    return path


def side_by_side(base: Path, commit: str, profile: str, seed: int, work: Path) -> str:
    """Both commits play the old commit's profile (a profile this branch changed, as it did quick's
    walk counts, would otherwise make the runs do different work)."""
    outs = {"old": work / f"old-{profile}-{seed}", "new": work / f"new-{profile}-{seed}"}
    old_profile = base / "config" / "profiles" / f"{profile}.toml"
    same = work / f"{profile}-{commit}.toml"
    same.write_text(old_profile.read_text())
    procs = [start(base, outs["old"], profile, seed), start(ROOT, outs["new"], str(same), seed)]
    for proc in procs:
        proc.wait()
    old, new = (result(outs[k]) for k in ("old", "new"))
    here = git_commit(ROOT) or "this checkout"

    def pct(a, b):
        return f"{a}/{b} ({100 * a / b:.0f} %)"

    rows = [
        ("wall time (s; both runs at once, so only the ratio means anything)", f"{old['wall_s']:.0f}",
         f"{new['wall_s']:.0f}", f"{new['wall_s'] / old['wall_s']:.2f}"),
        ("physics steps per near-body try", f"{old['steps_near']:.0f}", f"{new['steps_near']:.0f}",
         f"{new['steps_near'] / old['steps_near']:.2f}"),
        ("physics steps per walk", f"{old['steps_walk']:.0f}", f"{new['steps_walk']:.0f}",
         f"{new['steps_walk'] / old['steps_walk']:.2f}"),
        ("renders per near-body try", f"{old['renders_near']:.1f}", f"{new['renders_near']:.1f}", ""),
        ("renders per walk", f"{old['renders_walk']:.1f}", f"{new['renders_walk']:.1f}", ""),
        ("chassis turn per near-body try (median / max, mrad)",
         "{:.1f} / {:.1f}".format(1e3 * old["chassis"]["median_rad"], 1e3 * old["chassis"]["max_rad"]),
         "{:.1f} / {:.1f}".format(1e3 * new["chassis"]["median_rad"], 1e3 * new["chassis"]["max_rad"]), ""),
        ("simulated time of the run (s)", f"{old['sim_s']:.0f}", f"{new['sim_s']:.0f}", ""),
        ("near-body samples / tries", pct(old["near_samples"], old["near_tries"]),
         pct(new["near_samples"], new["near_tries"]), ""),
        ("walks that reached a toy / started", pct(old["walks_reached"], old["walks"]),
         pct(new["walks_reached"], new["walks"]), ""),
        ("evaluation near-body (grasp success)", pct(*old["eval_near"]), pct(*new["eval_near"]), ""),
        ("evaluation mobile (grasp success)", pct(*old["eval_mobile"]), pct(*new["eval_mobile"]), ""),
        ("R1 test error", f"{old['R1']:.4f}", f"{new['R1']:.4f}", ""),
        ("R2 test error", f"{old['R2']:.4f}", f"{new['R2']:.4f}", ""),
        ("near-body sample noise (quadratic-fit residual)", f"{old['noise']:.4f}", f"{new['noise']:.4f}", ""),
        ("every stage saturated", old["saturated"], new["saturated"], ""),
    ]
    return (f"Profile `{profile}` as at `{commit}`, seed {seed}: `{commit}` and `{here}` run at the same time "
            "on this machine.\n\n"
            + table(("", commit, here, "new / old"), rows))


def seed_table(profile: str, seeds: range, jobs: int, work: Path) -> str:
    outs = {s: work / f"new-{profile}-seed{s}" for s in seeds}
    pending = list(seeds)
    running: list[subprocess.Popen] = []
    while pending or running:
        while pending and len(running) < jobs:
            s = pending.pop(0)
            running.append(start(ROOT, outs[s], profile, s))
        running[0].wait()
        running = [p for p in running if p.poll() is None]
    rows = []
    for s, out in outs.items():
        try:
            r = result(out)
        except (OSError, KeyError, json.JSONDecodeError) as e:
            rows.append((s, f"failed ({type(e).__name__}; see {out / 'log.txt'})", *[""] * 9))
            continue
        epochs = " / ".join(f"{e}{'' if sat else ' (not saturated)'}" for _, e, sat, _ in r["stages"])
        rows.append((s, f"{r['wall_s']:.0f}", epochs, "yes" if r["saturated"] else "**no**",
                     f"{r['R1']:.4f}", f"{r['R2']:.4f}", f"{r['noise']:.4f}",
                     f"{r['walks_reached']}/{r['walks']}", f"{r['eval_near'][0]}/{r['eval_near'][1]}",
                     f"{r['eval_mobile'][0]}/{r['eval_mobile'][1]}"))
    header = ("seed", f"wall s ({jobs} at once)", "epochs per stage", "all saturated", "R1 test", "R2 test",
              "near-body noise", "walks reached/started", "eval near-body", "eval mobile")
    return (f"Profile `{profile}`, seeds {seeds[0]}-{seeds[-1]}, {jobs} runs at a time on this shared machine "
            "(wall times are loaded, not idle).\n\n" + table(header, rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="1bc20bf", help="the old commit to compare with")
    parser.add_argument("--profile", default="quick", help="learner profile of the side-by-side runs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=0, help="also run the quick profile on N seeds")
    parser.add_argument("--first-seed", type=int, default=0,
                        help="the first of them (0: docs/results/quick-seeds.md; else a page of its own, "
                             "for seeds the profile was not tuned on)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time for --seeds")
    parser.add_argument("--work", type=Path, default=None, help="folder for the runs (default: a temporary one)")
    parser.add_argument("--skip-compare", action="store_true", help="only the seed table")
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_speed-"))
    if not args.skip_compare:
        base = old_checkout(args.base, work)
        body = side_by_side(base, args.base, args.profile, args.seed, work)
        print(body)
        publish(f"sim-cost-{args.profile}", f"Simulator cost per try, beside {args.base} ({args.profile})", body)
    if args.seeds:
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        body = seed_table("quick", seeds, args.jobs, work)
        print(body)
        if args.first_seed:
            publish(f"quick-seeds-{seeds[0]}-{seeds[-1]}", f"The quick profile on seeds {seeds[0]}-{seeds[-1]}", body)
        else:
            publish("quick-seeds", "The quick profile over seeds", body)


if __name__ == "__main__":
    main()
