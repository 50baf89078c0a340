"""``devlearn [--backend sim] ...``: play the whole curriculum, evaluate, write the run folder."""

from __future__ import annotations

import argparse
import os
import re
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from devlearn.app.options import add_fleet_arguments, add_robot_arguments, add_set_argument, robot_options
from devlearn.errors import UsageError
from devlearn.learning.curriculum import Curriculum, RunSpec
from devlearn.learning.fleet import Bodies, check_robots, fleet_of
from devlearn.learning.stages import CURRICULA
from devlearn.recording.progress import ProgressSink
from devlearn.recording.telemetry import Sink, TeeSink
from devlearn.runs.checkpoint import CheckpointError, CheckpointStore, config_fingerprint, write_json_atomic
from devlearn.runs.folder import (
    CONFIG_FILE,
    REPORT_FILE,
    check_seed,
    read_run_config,
    robot_file_data,
    saved_robot_path,
)
from devlearn.runs.profile import LearnerConfig, apply_settings, check_fits_robot, load_profile, parse_setting
from devlearn.runs.provenance import provenance
from robot_hal import ConfigError, configfile, create_robot, robot_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robot_arguments(parser)
    parser.set_defaults(seed=None, backend=None)
    parser.add_argument("--profile", default=None,
                        help="learner profile: quick, default, paper, or a TOML path (default: default)")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: runs/<time>-<backend>-...)")
    parser.add_argument("--rerun", nargs="+", default=["save"], metavar="MODE",
                        help="telemetry: save (a .rrd in the run folder, default), serve (also serve it live "
                             "over gRPC, on 127.0.0.1 unless --rerun-bind), connect URL (also stream to a "
                             "running viewer), spawn (also open a viewer here), off")
    parser.add_argument("--rerun-bind", default=None, metavar="HOST:PORT",
                        help="where --rerun serve listens (default 127.0.0.1:9876; 0.0.0.0:PORT exposes the "
                             "unauthenticated stream to the whole network)")
    parser.add_argument("--curriculum", choices=CURRICULA, default=None,
                        help="developmental (default): the five LCAS stages; direct: shoulder and elbow are "
                             "freed with wrist and gripper, so R1 learns without the hand-eye stage (Fig. 9)")
    add_fleet_arguments(parser, None, "N simulated robots play the tries of stages 3-5 at once, each in a Ray actor "
                                      "of its own, for one learner (default 1; sim and emulated backends)")
    parser.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                        help="continue a run from its last checkpoint, without redoing finished stages")
    add_set_argument(parser)
    parser.set_defaults(func=run)


def rerun_mode(rerun: list[str]) -> tuple[str, str | None]:
    """``--rerun`` as (mode, url): save, serve, spawn, off, or connect URL."""
    if len(rerun) == 1 and rerun[0] in ("save", "serve", "spawn", "off"):
        return rerun[0], None
    if len(rerun) == 2 and rerun[0] == "connect":
        return "connect", rerun[1]
    raise UsageError(f"--rerun {' '.join(rerun)}: expected save, serve, spawn, connect URL or off")


def rerun_bind(text: str | None, mode: str) -> tuple[str, int] | None:
    """``--rerun-bind HOST:PORT`` (only with serve)."""
    if text is None:
        return None
    if mode != "serve":
        raise UsageError(f"--rerun-bind {text}: only with --rerun serve")
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(f"--rerun-bind {text}: expected HOST:PORT with a port in 1..65535")
    return host.strip("[]") or "127.0.0.1", int(port)


def make_recorder(mode: str, url: str | None, path: Path, image_every: int,
                  bind: tuple[str, int] | None = None, robots: int = 1) -> Sink | None:
    """The recording sink; every mode writes ``path``, a live viewer comes on top."""
    if mode == "off":
        return None
    from devlearn.recording.rerun_link import RerunSinkError
    from devlearn.recording.rerun_sink import RerunSink, default_blueprint

    try:
        return RerunSink(mode, path=path, url=url, bind=bind, image_every=image_every,
                         blueprint=default_blueprint(robots=robots))
    except RerunSinkError as e:
        raise UsageError(str(e)) from None


def safe_name(text: str) -> str:
    """A piece of a folder name: nothing in it can climb out of ``runs/``."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", text).lstrip(".") or "_"


def check_fits(cfg: LearnerConfig, robot, profile: str) -> None:
    """The profile against the robot built from the config (not connected yet)."""
    native = robot.head.camera_model.left
    try:
        check_fits_robot(cfg, robot.arm.specs, (native.width, native.height))
    except ValueError as e:
        raise ConfigError(f"profile {profile}: {e}") from None


def check_new_run_folder(run_dir: Path) -> None:
    """A new run goes into a folder that does not exist yet or is empty; never into one holding
    anything else (a run, or files that are not ours)."""
    if run_dir.is_symlink() or (run_dir.exists() and not run_dir.is_dir()):
        raise UsageError(f"--out {run_dir}: exists and is not a folder")
    if not run_dir.exists():
        return
    if (run_dir / CONFIG_FILE).exists():
        raise UsageError(f"--out {run_dir}: already holds a run (use --resume {run_dir} or another --out)")
    try:
        entries = sorted(p.name for p in run_dir.iterdir())
    except OSError as e:
        raise UsageError(f"--out {run_dir}: cannot list the folder ({e.strerror})") from None
    if entries:
        raise UsageError(f"--out {run_dir}: holds files that are not a devlearn run ({entries[0]}, ...); "
                         "choose an empty or new folder")


def make_run_folder(run_dir: Path) -> None:
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"--out {run_dir}: cannot create the folder ({e.strerror})") from None
    if not os.access(run_dir, os.W_OK | os.X_OK):
        raise UsageError(f"--out {run_dir}: the folder is not writable")


def first_difference(then, now, key: str = "") -> str | None:
    """The first key (or item of lists as long as each other) whose value differs, as
    ``key: then then, now now`` (None when equal)."""
    if isinstance(then, dict) and isinstance(now, dict):
        for k in sorted(set(then) | set(now)):
            found = first_difference(then.get(k), now.get(k), f"{key}.{k}" if key else k)
            if found:
                return found
        return None
    if isinstance(then, list) and isinstance(now, list) and len(then) == len(now):
        return next((found for i, (a, b) in enumerate(zip(then, now, strict=True))
                     if (found := first_difference(a, b, f"{key}[{i}]"))), None)
    if then != now:
        return f"{key or '(top level)'}: {configfile.describe(then)} then, {configfile.describe(now)} now"
    return None


def _resolve(args: argparse.Namespace) -> tuple[RunSpec, Path, LearnerConfig, Path | None]:
    """The run's identity: from the options for a new run, from the run folder when resuming (where
    any option given must agree with what the run used)."""
    if args.resume is None:
        args.backend = args.backend or "sim"
        cfg, _ = apply_settings(load_profile(args.profile or "default"), args.set)
        robot_path = args.config or robot_class(args.backend).default_config
        robot_path = robot_path.resolve() if robot_path else None  # --resume works from any folder
        robot_data = robot_file_data(robot_path)
        seed = 0 if args.seed is None else args.seed
        check_seed(seed)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = safe_name(f"{stamp}-{args.backend}-{cfg.profile}-s{seed}")
        run_dir = args.out or Path("runs") / name
        check_new_run_folder(run_dir)
        robots = 1 if args.robots is None else args.robots
        check_robots(robots, args.backend, args.address)
        spec = RunSpec(args.backend, seed, configfile.to_plain(cfg), robot_data, args.curriculum or "developmental",
                       robots)
        return spec, run_dir, cfg, robot_path
    for option, value in (("--config", args.config), ("--out", args.out), ("--set", args.set or None)):
        if value is not None:
            raise UsageError(f"--resume {args.resume}: {option} cannot change a run (it uses its own config "
                             "and folder); leave it out")
    saved, cfg = read_run_config(args.resume, "--resume")
    profile = load_profile(args.profile) if args.profile else None
    given = {"--backend": (args.backend, saved["backend"]), "--seed": (args.seed, saved["seed"]),
             "--curriculum": (args.curriculum, saved.get("curriculum", "developmental")),
             "--profile": (profile and profile.profile, saved["learner"]["profile"]),
             "--robots": (args.robots, saved.get("robots", 1))}
    for option, (value, used) in given.items():
        if value is not None and value != used:
            raise UsageError(f"--resume {args.resume}: the run used {option} {used}, not {value}")
    changed = profile and first_difference(saved["learner"], configfile.to_plain(profile))
    if changed:  # the same name, other values: the run goes on only with what it started with
        raise UsageError(f"--resume {args.resume}: --profile {args.profile} changed since the run started "
                         f"({changed}); the run goes on with its saved profile only: leave --profile out")
    robot_path = saved_robot_path(saved, args.resume, "--resume")
    if (args.resume / REPORT_FILE).exists():
        raise UsageError(f"--resume {args.resume}: the run is finished ({REPORT_FILE} written); play new games with "
                         f"devlearn evaluate --run {args.resume}")
    spec = RunSpec.from_saved(saved)
    check_robots(spec.robots, spec.backend, args.address)
    return spec, args.resume, cfg, robot_path


def run(args: argparse.Namespace) -> int:
    # The validation pass: options, profile, robot config and run folder, before anything is made.
    mode, url = rerun_mode(args.rerun)
    bind = rerun_bind(args.rerun_bind, mode)
    spec, run_dir, cfg, robot_path = _resolve(args)
    if mode == "serve":  # a port that cannot be served is refused before the run folder is made
        from devlearn.recording.rerun_link import DEFAULT_PORT, RerunSinkError, check_servable

        try:
            check_servable(*(bind or ("127.0.0.1", DEFAULT_PORT)))
        except RerunSinkError as e:
            raise UsageError(str(e)) from None
    fingerprint = config_fingerprint(spec.as_dict())
    robot = create_robot(spec.backend, robot_path, seed=spec.seed, **robot_options(args))
    check_fits(cfg, robot, cfg.profile)
    # A folder with config.json and no checkpoint yet (a start that failed) resumes from stage 1.
    resume = args.resume is not None and CheckpointStore(run_dir).exists()
    if args.resume is None:
        make_run_folder(run_dir)
        write_json_atomic(run_dir / CONFIG_FILE, {**spec.as_dict(),
                                                  "robot_config": str(robot_path) if robot_path else None,
                                                  "set": dict(parse_setting(t) for t in args.set),
                                                  "fingerprint": fingerprint, "devlearn": provenance()})
    console = Console(stderr=True)
    progress = ProgressSink(console, cfg)
    sink = TeeSink([progress])
    curriculum = Curriculum(robot, cfg, spec, run_dir, sink, fingerprint)
    if resume:  # the checkpoint is checked whole before anything moves
        try:
            curriculum.restore()
        except CheckpointError as e:
            raise UsageError(str(e)) from None
    console.print(f"devlearn: backend {spec.backend}, profile {cfg.profile}, {spec.curriculum} curriculum, "
                  f"seed {spec.seed}, run folder {run_dir}", soft_wrap=True)
    # A resumed run records beside the first recording instead of overwriting it.
    recording = f"recording-resumed-{time.strftime('%Y%m%d-%H%M%S')}.rrd" if args.resume else "recording.rrd"
    recorder = make_recorder(mode, url, run_dir / recording, cfg.recording.image_every, bind, spec.robots)
    if getattr(recorder, "mode", None) == "serve":
        console.print(f"rerun: serving the recording live at {recorder.url} (connect a viewer: rerun {recorder.url})")
    if recorder is not None:
        sink.sinks.append(recorder)
    try:
        if spec.robots > 1:
            console.print(f"fleet: starting {spec.robots - 1} more {spec.backend} robots on "
                          + (f"the Ray cluster at {args.address}" if args.address else "a local Ray"))
        bodies = Bodies(spec.robots, spec.backend, robot_path, spec.robot, spec.seed, spec.learner, spec.curriculum,
                        args.address)
        with robot, fleet_of(bodies) as fleet:
            if fleet is not None:
                console.print(f"fleet: {fleet.size - 1} more robots up, on {fleet.nodes} Ray node(s)")
            sink.describe_robot(robot)
            curriculum.attach(fleet)
            report = curriculum.run(resume=resume, on_evaluation=progress.evaluation)
    finally:
        sink.close()
    print_summary(report, run_dir, run_dir / recording if recorder is not None else None)
    return 0


def print_summary(report: dict, run_dir: Path, recording: Path | None = None) -> None:
    console = Console()
    table = Table(title=f"devlearn run: {report['profile']} profile, seed {report['seed']}, "
                        f"{report['wall_s']:.1f} s wall")
    for col in ("#", "constraint lifted", "ability", "saturated", "epochs", "samples", "G final", "wall s"):
        table.add_column(col)
    for k, st in enumerate(report["stages"], 1):
        if st["G_final"] is None:  # lifted with the next stage (direct curriculum)
            table.add_row(str(k), st["constraint"], st["ability"], "-", "0", "-", "-", "-")
            continue
        table.add_row(str(k), st["constraint"], st["ability"], "yes" if st["saturated"] else "[red]no[/]",
                      str(st["epochs"]), str(st["samples"]), f"{st['G_final']:.4f}", f"{st['wall_s']:.1f}")
    console.print(table)
    for name, net in report["networks"].items():
        console.print(f"{name}: {net['centres']} centres, test error {net['test_error']:.4f} "
                      f"on {net['test_samples']} test samples")
    for name, ev in report["evaluation"].items():
        console.print(f"evaluation {name}: {ev['successes']}/{ev['trials']} = {ev['success_rate']:.0%}")
    console.print(f"run folder: {run_dir}")
    if recording is not None and recording.is_file():
        console.print(f"recording: {recording} ({recording.stat().st_size / 1e6:.1f} MB); "
                      f"open it with: devlearn view {run_dir}", soft_wrap=True)
