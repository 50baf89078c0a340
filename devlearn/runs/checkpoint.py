"""Atomic writes and the per-stage checkpoint of a run folder.

A checkpoint is "the state after stage k": a JSON manifest naming the config fingerprint, the
stage index, the per-stage results and the npz files holding arrays and networks. Files are
written first under fresh names, then the manifest is replaced atomically, so a process killed
between two writes leaves the previous manifest (and the files it references) intact.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import tempfile
import uuid
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

MANIFEST = "checkpoint.json"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint is missing, half written, or belongs to another configuration."""


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable; not every platform allows opening a directory.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _file_mode() -> int:
    """What ``open()`` would give a new file: 0666 less the umask (mkstemp alone gives 0600)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)
    return path


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """JSON (sorted keys, indented, UTF-8) written atomically."""
    text = json.dumps(obj, indent=2, sort_keys=True, allow_nan=False)
    return write_bytes_atomic(path, (text + "\n").encode("utf-8"))


def save_npz_atomic(path: str | os.PathLike, **arrays: np.ndarray) -> Path:
    """``np.savez`` into memory, then an atomic write (``np.savez`` alone would leave half files)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return write_bytes_atomic(path, buf.getvalue())


def config_fingerprint(config: Any) -> str:
    """Stable SHA-256 of a JSON-serialisable config (dict key order does not matter)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass
class Checkpoint:
    """What was saved after stage ``stage`` (0-based index of the last completed stage)."""

    stage: int
    fingerprint: str
    results: list[dict] = field(default_factory=list)
    arrays: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


class CheckpointStore:
    """Saves and loads the checkpoint of one run folder.

    ``save(stage, fingerprint, results, arrays, extra)`` writes each entry of ``arrays`` (a name ->
    dict of numpy arrays, e.g. a network's ``state_dict()``) to ``ckpt/<name>-s<stage>-<token>.npz``, then
    the manifest. ``load(fingerprint)`` checks the manifest, the fingerprint and every file (with
    its SHA-256) and raises :class:`CheckpointError` naming the folder and the problem.
    """

    def __init__(self, run_dir: str | os.PathLike) -> None:
        self.run_dir = Path(run_dir)
        self.data_dir = self.run_dir / "ckpt"

    @property
    def manifest_path(self) -> Path:
        return self.run_dir / MANIFEST

    def exists(self) -> bool:
        return self.manifest_path.is_file()

    def _error(self, what: str) -> CheckpointError:
        return CheckpointError(f"checkpoint in {self.run_dir}: {what}")

    def save(
        self,
        stage: int,
        fingerprint: str,
        results: list[dict],
        arrays: Mapping[str, Mapping[str, np.ndarray]] | None = None,
        extra: dict | None = None,
    ) -> Path:
        if stage < 0:
            raise ValueError(f"checkpoint stage must be >= 0, got {stage}")
        files: dict[str, dict] = {}
        # A fresh token per save, so re-saving a stage never overwrites a file the old manifest uses.
        token = uuid.uuid4().hex[:8]
        for name, group in (arrays or {}).items():
            if not name or "/" in name or name.startswith("."):
                raise ValueError(f"checkpoint array group name {name!r} must be a plain file stem")
            rel = f"ckpt/{name}-s{stage}-{token}.npz"
            save_npz_atomic(self.run_dir / rel, **group)
            files[name] = {"path": rel, "sha256": _sha256(self.run_dir / rel)}
        manifest = {
            "format": FORMAT_VERSION,
            "fingerprint": fingerprint,
            "stage": stage,
            "results": results,
            "files": files,
            "extra": extra or {},
        }
        # The manifest is the commit point: until it is replaced the previous checkpoint stays valid.
        write_json_atomic(self.manifest_path, manifest)
        self._remove_stale(set(f["path"] for f in files.values()))
        return self.manifest_path

    def _remove_stale(self, keep: set[str]) -> None:
        if not self.data_dir.is_dir():
            return
        for p in self.data_dir.glob("*.npz"):
            if f"ckpt/{p.name}" not in keep:
                p.unlink(missing_ok=True)

    def load(self, fingerprint: str | None = None) -> Checkpoint:
        """The saved state; ``fingerprint`` (if given) must equal the one saved."""
        if not self.manifest_path.is_file():
            raise self._error(f"no {MANIFEST} (nothing to resume)")
        try:
            manifest = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise self._error(f"{MANIFEST} is unreadable ({str(exc)[:80]})") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_VERSION:
            raise self._error(f"{MANIFEST} is not a devlearn checkpoint of format {FORMAT_VERSION}")
        for key, kind, name in (("fingerprint", str, "a string"), ("stage", int, "an integer"),
                                ("results", list, "a list"), ("files", dict, "an object")):
            if not isinstance(manifest.get(key), kind) or isinstance(manifest.get(key), bool):
                raise self._error(f"{MANIFEST}: {key} missing or not {name}")
        if manifest["stage"] < 0:
            raise self._error(f"{MANIFEST}: stage {manifest['stage']} is negative")
        if not all(isinstance(r, dict) for r in manifest["results"]):
            raise self._error(f"{MANIFEST}: results must be objects")
        if not isinstance(manifest.get("extra", {}), dict):
            raise self._error(f"{MANIFEST}: extra must be an object")
        if fingerprint is not None and manifest["fingerprint"] != fingerprint:
            raise self._error(
                f"config fingerprint {manifest['fingerprint'][:12]} does not match this run's "
                f"{fingerprint[:12]} (the config changed; start a new run)"
            )
        arrays: dict[str, dict[str, np.ndarray]] = {}
        for name, entry in manifest["files"].items():
            rel = entry.get("path") if isinstance(entry, dict) else None
            if not (isinstance(rel, str) and isinstance(entry.get("sha256"), str)
                    and re.fullmatch(r"ckpt/[A-Za-z0-9_.-]+\.npz", rel) and ".." not in rel):
                raise self._error(f"{MANIFEST}: files.{name}: expected a ckpt/*.npz path and its sha256")
            path = self.run_dir / rel
            if not path.is_file():
                raise self._error(f"file {rel} referenced by {MANIFEST} is missing")
            if _sha256(path) != entry["sha256"]:
                raise self._error(f"file {rel} does not match its checksum (half written?)")
            try:
                with np.load(path, allow_pickle=False) as z:
                    arrays[name] = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
                raise self._error(f"file {rel} is unreadable ({exc})") from None
        return Checkpoint(
            stage=manifest["stage"],
            fingerprint=manifest["fingerprint"],
            results=list(manifest["results"]),
            arrays=arrays,
            extra=dict(manifest.get("extra", {})),
        )


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
