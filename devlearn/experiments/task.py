"""One run of an experiment, on whichever node Ray puts it: ``devlearn --backend ...`` itself, as a
child process in a scratch folder, so the run folder is made by exactly the standalone code path.

Nodes share no filesystem, so the run folder travels as data: the driver sends the files of a
half-finished run (resumed with ``--resume``), and the task yields a snapshot of the folder after
every checkpoint and the whole folder at the end. No file of the driver's is ever read here.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from devlearn.runs.checkpoint import MANIFEST

CONFIG_FILE = "config.json"
POLL_S = 0.5


def _toml_value(v) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    return json.dumps(v)  # a JSON string is a TOML basic string


def profile_toml(learner: dict) -> str:
    """A whole resolved profile (plain data, as in a run's config.json) as a TOML file that loads
    back into the same config: one inline table per top-level key."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in learner.items())


def folder_files(run_dir: Path, record: bool) -> dict[str, bytes]:
    """Every file of a run folder by relative path (``.rrd`` recordings only when asked), read while
    the run may be writing its next checkpoint: read again until the manifest's files are all there."""
    for _ in range(20):
        out = {}
        for p in sorted(run_dir.rglob("*")):
            if p.is_file() and not p.name.startswith(".") and (record or p.suffix != ".rrd"):
                try:
                    out[p.relative_to(run_dir).as_posix()] = p.read_bytes()
                except FileNotFoundError:  # replaced by the checkpoint being written
                    continue
        try:
            files = json.loads(out[MANIFEST])["files"].values() if MANIFEST in out else []
        except (json.JSONDecodeError, KeyError):
            files = None
        if files is not None and all(f["path"] in out for f in files):
            return out
        time.sleep(0.05)
    raise RuntimeError(f"{run_dir}: no consistent snapshot of the checkpoint")


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    # If the Ray worker is killed (Ctrl-C on the driver, a cancelled task) the run gets SIGTERM and
    # stops the way a standalone run does, instead of running on as an orphan.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _relocate_robot_config(run_dir: Path, backend: str) -> None:
    """A run begun on another node names that node's robot TOML; resume with this node's copy of
    the backend's shipped description (the robot data itself is in config.json and fingerprinted)."""
    from robot_hal import robot_class

    path = run_dir / CONFIG_FILE
    saved = json.loads(path.read_text())
    if saved.get("robot_config") and not Path(saved["robot_config"]).exists():
        default = robot_class(backend).default_config
        saved["robot_config"] = str(default) if default else None
        path.write_text(json.dumps(saved, indent=2, sort_keys=True) + "\n")


def _node() -> str:
    """This machine's name and, inside Ray, the node's id (several nodes can share one machine)."""
    try:
        import ray

        return f"{os.uname().nodename}/{ray.get_runtime_context().get_node_id()[:12]}"
    except Exception:  # noqa: BLE001 - outside Ray (a direct call) there is no node id
        return os.uname().nodename


def devlearn_argv(job: dict, run_dir: Path, profile: Path, resume: bool) -> list[str]:
    rerun = ["--rerun", "save" if job["record"] else "off"]
    if resume:
        return ["--resume", str(run_dir), *rerun]
    robots = ["--robots", str(job["robots"])] if job.get("robots", 1) > 1 else []
    return ["--backend", job["backend"], "--profile", str(profile), "--seed", str(job["seed"]),
            "--curriculum", job["curriculum"], *robots, *rerun, "--out", str(run_dir)]


def last_line(stderr: str, otherwise: str) -> str:
    """A failed devlearn's one-line error: the last line it wrote, or ``otherwise``."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else otherwise


def replay_job(job: dict, source: dict[str, bytes]) -> Iterator[dict]:
    """One replay (``devlearn replay``) of the run whose files are ``source``, under the job's
    overrides; yields one ``{"kind": "finished" | "failed", "files", "wall_s", "error"}``."""
    t0 = time.monotonic()
    scratch = Path(tempfile.mkdtemp(prefix="devlearn-replay-"))
    try:
        for rel, data in source.items():
            (scratch / "source" / rel).parent.mkdir(parents=True, exist_ok=True)
            (scratch / "source" / rel).write_bytes(data)
        out = scratch / "out"
        argv = [sys.executable, "-m", "devlearn", "replay", str(scratch / "source"), "--out", str(out), "--no-figures"]
        for key, value in job["overrides"].items():
            argv += ["--set", f"{key}={_toml_value(value)}"]
        done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                              text=True, preexec_fn=_die_with_parent if sys.platform == "linux" else None)
        ok = done.returncode == 0 and (out / "report.json").exists()
        error = None if ok else last_line(done.stderr, f"devlearn replay exited with code {done.returncode}")
        yield {"kind": "finished" if ok else "failed", "error": error, "wall_s": time.monotonic() - t0,
               "node": _node(), "files": folder_files(out, False) if ok else {}}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def run_job(job: dict, partial: dict[str, bytes] | None) -> Iterator[dict]:
    """Make one run folder; yields ``{"kind": "checkpoint", "files"}`` after each stage, then one
    ``{"kind": "finished" | "failed", "files", "wall_s", "error"}``."""
    t0 = time.monotonic()
    scratch = Path(tempfile.mkdtemp(prefix="devlearn-experiment-"))
    run_dir = scratch / job["id"]
    profile = scratch / f"{job['learner']['profile']}.toml"
    profile.write_text(profile_toml(job["learner"]))
    resume = bool(partial) and MANIFEST in partial
    if resume:
        for rel, data in partial.items():
            (run_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            (run_dir / rel).write_bytes(data)
        _relocate_robot_config(run_dir, job["backend"])
    log = scratch / "devlearn.log"
    proc = None
    try:
        with log.open("wb") as err:
            argv = [sys.executable, "-m", "devlearn", *devlearn_argv(job, run_dir, profile, resume)]
            proc = subprocess.Popen(argv,
                                    stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL,
                                    preexec_fn=_die_with_parent if sys.platform == "linux" else None)
            seen = None
            while proc.poll() is None:
                time.sleep(POLL_S)
                manifest = run_dir / MANIFEST
                stamp = manifest.stat().st_mtime_ns if manifest.exists() else None
                if stamp != seen and (run_dir / CONFIG_FILE).exists():
                    seen = stamp
                    yield {"kind": "checkpoint", "files": folder_files(run_dir, job["record"])}
        ok = proc.returncode == 0 and (run_dir / "report.json").exists()
        error = None if ok else last_line(log.read_text(errors="replace"),
                                          f"devlearn exited with code {proc.returncode}")
        yield {"kind": "finished" if ok else "failed", "error": error, "wall_s": time.monotonic() - t0,
               "node": _node(),
               "files": folder_files(run_dir, job["record"]) if run_dir.exists() else {}}
    finally:
        if proc is not None and proc.poll() is None:  # cancelled: stop the run as Ctrl-C would
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        shutil.rmtree(scratch, ignore_errors=True)
