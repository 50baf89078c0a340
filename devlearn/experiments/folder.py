"""The experiment folder on the driver: what was asked, which runs are done, and the run folders.

    OUT/experiment.json   the spec as resolved (every run's job), its fingerprint, the code that made it
                          (a folder of other code is refused), each invocation's engine
    OUT/spec.toml         the spec file as given
    OUT/runs/<run id>/    one ordinary run folder per run, as ``devlearn --backend ...`` writes it
    OUT/attempts.json     run id -> its last attempt: finished or failed (with the one-line error),
                          the node that ran it, its wall time

A run is finished when its folder holds report.json, half-finished when it holds a checkpoint.
"""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path

from devlearn.errors import UsageError
from devlearn.experiments.spec import Spec
from devlearn.runs.checkpoint import MANIFEST, write_bytes_atomic, write_json_atomic
from devlearn.runs.provenance import provenance
from robot_hal import configfile

EXPERIMENT_FILE = "experiment.json"
ATTEMPTS_FILE = "attempts.json"
REPORT_FILE = "report.json"
ATTEMPT_RESULTS = ("finished", "failed")


def read_object(path: Path) -> dict:
    """A JSON object this code wrote; anything else (truncated, a list, not UTF-8) is a one-line
    ConfigError naming the file."""
    data = configfile.read_json(path)
    if not isinstance(data, dict):
        raise UsageError(f"{path}: expected a JSON object as devlearn writes it, got {type(data).__name__}")
    return data


def read_meta(root: Path) -> dict | None:
    """experiment.json of ``root`` (None when there is none), checked for what the readers use."""
    path = root / EXPERIMENT_FILE
    if not path.is_file():
        return None
    meta = read_object(path)
    runs = meta.get("runs")
    if not isinstance(runs, list) or not all(isinstance(r, dict) and isinstance(r.get("id"), str)
                                             and isinstance(r.get("overrides"), dict) for r in runs):
        raise UsageError(f"{path}: runs: expected the list of the grid's runs (each with an id and overrides); "
                         f"not an experiment.json devlearn wrote")
    for key, kind in (("name", str), ("swept", dict), ("engine", (dict, type(None))), ("code", dict),
                      ("invocations", list)):
        if key in meta and not isinstance(meta[key], kind):
            raise UsageError(f"{path}: {key}: not as devlearn writes it (got {configfile.describe(meta[key])})")
    for key in meta.get("swept", {}):  # each names a figure file: a profile key, never a path
        if not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
            raise UsageError(f"{path}: swept: {key!r} is not a profile key")
    return meta


def read_attempts(root: Path) -> dict[str, dict]:
    """attempts.json of ``root`` ({} when there is none): run id -> its last attempt."""
    path = root / ATTEMPTS_FILE
    if not path.is_file():
        return {}
    attempts = read_object(path)
    for run_id, a in attempts.items():
        if not isinstance(a, dict) or a.get("result") not in ATTEMPT_RESULTS or not isinstance(a.get("error"),
                                                                                               str | None):
            raise UsageError(f"{path}: {run_id}: expected {{result: finished or failed, error: ...}}, got "
                             f"{configfile.describe(a)}")
    return attempts


class ExperimentFolder:
    def __init__(self, root: Path):
        self.root = root
        self.runs_dir = root / "runs"

    # -- identity -------------------------------------------------------------------------------------
    def read_meta(self) -> dict | None:
        """experiment.json as an object (its fingerprint says whose it is), None when there is none."""
        path = self.root / EXPERIMENT_FILE
        return read_object(path) if path.is_file() else None

    def claim(self, spec: Spec, extra: dict | None = None) -> bool:
        """Make this folder the spec's experiment (with ``extra`` in its experiment.json), or check it
        already is; True when it was new.
        A folder holding another experiment, or anything else, is left untouched (UsageError)."""
        meta = self.read_meta()
        code = provenance()
        if meta is not None:
            if meta.get("fingerprint") != spec.fingerprint:
                raise UsageError(f"--out {self.root}: holds another experiment ({meta.get('name')!r} from "
                                 f"{meta.get('spec')}, or this spec or its profile changed); choose another --out")
            made = meta.get("code")
            if isinstance(made, dict) and made != code:  # a folder from before this check has none
                raise UsageError(f"--out {self.root}: its runs are of devlearn {made.get('version')} at commit "
                                 f"{made.get('commit') or 'none'}, this is {code['version']} at "
                                 f"{code['commit'] or 'none'}; finish it on that code, or choose another --out")
            return False
        if self.root.exists() and (not self.root.is_dir() or any(self.root.iterdir())):
            raise UsageError(f"--out {self.root}: not empty and not an experiment folder; choose another --out")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(self.root / "spec.toml", spec.path.read_bytes())
            write_json_atomic(self.root / EXPERIMENT_FILE, {
                "name": spec.name, "spec": str(spec.path), "fingerprint": spec.fingerprint, "backend": spec.backend,
                "profile": spec.profile, "record": spec.record, "fixed": spec.fixed, "swept": spec.swept,
                "runs": [r.as_dict() for r in spec.runs], "code": code, "engine": None, "invocations": [],
                **(extra or {})})
        except OSError as e:
            raise UsageError(f"--out {self.root}: cannot write there ({e.strerror or e})") from None
        return True

    def set_engine(self, engine: dict) -> None:
        """The engine of this invocation: ``engine`` is the last one, ``invocations`` each one's."""
        meta = self.read_meta() or {}
        invocations = [*meta.get("invocations", []),
                       {**engine, "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}]
        write_json_atomic(self.root / EXPERIMENT_FILE, {**meta, "engine": engine, "invocations": invocations})

    # -- runs -----------------------------------------------------------------------------------------
    def run_dir(self, run_id: str) -> Path:
        return self.runs_dir / run_id

    def finished(self, run_id: str) -> bool:
        return (self.run_dir(run_id) / REPORT_FILE).is_file()

    def partial(self, run_id: str) -> dict[str, bytes] | None:
        """The files of a half-finished run (to resume from its checkpoint), or None."""
        folder = self.run_dir(run_id)
        if not (folder / MANIFEST).is_file():
            return None
        return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
                if p.is_file() and not p.name.startswith(".")}

    def store(self, run_id: str, files: dict[str, bytes], finished: bool) -> None:
        """Write a run folder's files as they came from its node. The checkpoint manifest (and for a
        finished run report.json) go last, so a driver killed mid-write leaves a resumable folder;
        files the new manifest no longer uses are removed."""
        folder = self.run_dir(run_id)
        last = [MANIFEST, REPORT_FILE]
        for rel in sorted(files, key=lambda r: (r in last, last.index(r) if r in last else 0, r)):
            write_bytes_atomic(folder / rel, files[rel])
        stale = [p for p in folder.rglob("*") if p.is_file() and p.relative_to(folder).as_posix() not in files]
        for p in stale:
            p.unlink()

    def reset(self, run_id: str) -> None:
        shutil.rmtree(self.run_dir(run_id), ignore_errors=True)

    # -- attempts -----------------------------------------------------------------------------------
    def attempts(self) -> dict[str, dict]:
        return read_attempts(self.root)

    def record_attempt(self, run_id: str, item: dict) -> None:
        attempts = self.attempts()
        attempts[run_id] = {"result": item["kind"], "error": item.get("error"), "node": item.get("node"),
                            "wall_s": item.get("wall_s")}
        write_json_atomic(self.root / ATTEMPTS_FILE, attempts)

    def failures(self) -> dict[str, str]:
        """Run id -> error of the runs whose last attempt failed and that have not finished since."""
        return {k: a["error"] for k, a in self.attempts().items() if a["result"] == "failed" and not self.finished(k)}
