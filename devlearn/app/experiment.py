"""``devlearn experiment run SPEC.toml`` runs a grid of ordinary runs on Ray (this machine, or a
cluster by ``--address``); ``devlearn experiment replay SOURCE SPEC.toml`` replays every finished run
of SOURCE under a grid of learner keys, on Ray likewise; ``devlearn experiment report DIR``
aggregates the run folders it finds."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="{run,replay,report}",
                                parser_class=type(parser))
    run_p = sub.add_parser("run", help="run (or resume) every run of a spec",
                           description="Run every run of SPEC (a .toml path, or a shipped spec by name: quick-smoke, "
                                       "default-5, campaign-default, campaign-paper, paper, lcas-sweep). Rerun the "
                                       "same command to resume: finished runs are skipped, half-finished ones resume.")
    run_p.add_argument("spec", help="experiment spec: a TOML path or a shipped spec name")
    run_p.add_argument("--out", type=Path, default=None, help="experiment folder (default: runs/experiment-<name>)")
    _engine_arguments(run_p)
    run_p.set_defaults(func=run)
    rp = sub.add_parser("replay", help="replay every finished run of a folder under a grid of learner keys",
                        description="Replay (devlearn replay) every finished run under SOURCE once per point of "
                                    "SPEC's [overrides] grid of learner keys (r1.*, r2.*, lcas.*, fewer training "
                                    "samples), without a robot. Rerun the same command to resume.")
    rp.add_argument("source", type=Path, help="a folder of finished runs (an experiment folder, or any)")
    rp.add_argument("spec", help="replay spec: a TOML file with name and [overrides]")
    rp.add_argument("--out", type=Path, default=None, help="replay folder (default: runs/replay-<name>)")
    _engine_arguments(rp)
    rp.set_defaults(func=replay)
    rep = sub.add_parser("report", help="aggregate an experiment folder: figures, results.md, results.json")
    rep.add_argument("dir", type=Path, help="experiment folder (finished or not)")
    rep.add_argument("--out", type=Path, default=None,
                     help="where figures/, results.md and results.json go (default: DIR itself)")
    rep.set_defaults(func=report)


def _engine_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--address", default=None,
                   help="an existing Ray cluster (HOST:PORT of `ray start --head`, or auto); default: "
                        "a local Ray on this machine's cores")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: one per CPU)")
    p.add_argument("--nice", type=int, default=0,
                   help="the local Ray's workers' niceness, 0..19 (default 0: the driver's priority; 19 "
                        "yields the CPU to everything else); a cluster's is set by its ray start")


def run(args: argparse.Namespace) -> int:
    from devlearn.experiments.spec import load_spec

    spec = load_spec(args.spec)  # spec errors: one line, exit 2, before anything is written
    return _drive(args, spec, args.out or Path("runs") / f"experiment-{spec.name}")


def replay(args: argparse.Namespace) -> int:
    from devlearn.errors import UsageError
    from devlearn.experiments.aggregate import load_runs
    from devlearn.experiments.spec import load_replay_spec
    from devlearn.experiments.task import folder_files, replay_job

    if not args.source.is_dir():
        raise UsageError(f"experiment replay {args.source}: no such folder")
    sources, _, _ = load_runs(args.source)
    if not sources:
        raise UsageError(f"experiment replay {args.source}: no finished run in it")
    spec, folders = load_replay_spec(args.spec, sources)

    def source_files(job) -> dict:  # what a replay reads of its run: no checkpoint, no recording
        return {rel: data for rel, data in folder_files(folders[job.id], False).items()
                if rel in ("config.json", "report.json") or rel.startswith("pools/")}

    return _drive(args, spec, args.out or Path("runs") / f"replay-{spec.name}", task=replay_job,
                  inputs=source_files, meta={"replay_of": str(args.source.resolve())})


def _drive(args: argparse.Namespace, spec, out: Path, task=None, inputs=None, meta: dict | None = None) -> int:
    """Run ``spec``'s jobs into the folder ``out`` on Ray, resuming what is there; the exit code."""
    from devlearn.errors import UsageError
    from devlearn.experiments.engine import RayEngine, Stopped, check_address, import_ray
    from devlearn.experiments.folder import ExperimentFolder
    from devlearn.experiments.status import ExperimentProgress

    import_ray()  # without Ray: the install hint, exit 2
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: need at least 1")
    if not 0 <= args.nice <= 19:
        raise UsageError(f"--nice {args.nice}: expected 0 (the driver's priority) to 19")
    if args.address:
        check_address(args.address)  # before the folder is made: an unreachable cluster writes nothing
    folder = ExperimentFolder(out)
    folder.claim(spec, meta)
    todo = [job for job in spec.runs if not folder.finished(job.id)]
    resuming = sum(folder.partial(job.id) is not None for job in todo)
    if not todo:
        print(f"experiment {spec.name}: all {len(spec.runs)} runs finished in {out}; "
              f"devlearn experiment report {out}", file=sys.stderr)
        return 0
    engine = RayEngine(args.address, args.workers, args.nice, task, max(job.robots for job in spec.runs))
    try:
        info = engine.info()
        folder.set_engine(info)
        progress = ExperimentProgress(len(spec.runs), len(spec.runs) - len(todo), engine.slots)
        progress.say(f"experiment {spec.name}: {len(spec.runs)} runs ({len(spec.runs) - len(todo)} finished before, "
                     f"{resuming} to resume) on ray {info['version']}, {info['nodes']} node(s), {info['cpus']} CPUs, "
                     f"{engine.slots} at once; folder {out}")
        if args.address:
            progress.say(f"joined the Ray cluster at {info['address']} (--address {args.address})")

        def on_result(run_id: str, item: dict) -> None:
            if item["kind"] == "started":
                progress.started(run_id)
                return
            if item["kind"] == "checkpoint":
                progress.checkpoint(run_id, item.get("stage"))
                return
            folder.record_attempt(run_id, item)
            progress.result(run_id, item)

        # SIGTERM only sets a flag the engine reads each second: raised inside Ray's wait, an
        # exception would come out as a SystemError.
        terminated = threading.Event()
        previous = signal.signal(signal.SIGTERM, lambda signum, frame: terminated.set())
        try:
            engine.run(todo, folder, on_result, stop=terminated.is_set, inputs=inputs)
        except (KeyboardInterrupt, Stopped) as e:
            done = sum(folder.finished(j.id) for j in spec.runs)
            print(f"devlearn experiment: {'interrupted' if isinstance(e, KeyboardInterrupt) else 'terminated'}; "
                  f"runs stopped, {done}/{len(spec.runs)} finished runs kept in {out}; rerun the same command to "
                  f"resume", file=sys.stderr)
            return 130 if isinstance(e, KeyboardInterrupt) else 143
        finally:
            signal.signal(signal.SIGTERM, previous)
    finally:
        engine.shutdown()
    failed = folder.failures()
    progress.say(f"experiment {spec.name}: {len(spec.runs) - len(failed)}/{len(spec.runs)} finished, "
                 f"{len(failed)} failed; devlearn experiment report {out}")
    return 1 if failed else 0


def report(args: argparse.Namespace) -> int:
    from devlearn.experiments.report import write_report

    written = write_report(args.dir, args.out)
    for path in written:
        print(path)
    return 0
