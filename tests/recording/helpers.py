"""Shared by the recording tests: the micro profile, the CLI, a recording read back."""

import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pyarrow as pa

MICRO = str(Path(__file__).with_name("micro.toml"))


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


class Recording:
    """A recording read with Rerun's own reader: rows per entity, each a dict of column -> value."""

    def __init__(self, path: Path):
        from rerun.chunk import RrdReader

        reader = RrdReader(str(path))
        self.blueprints = len(reader.blueprints())
        self.rows: dict[str, list[dict]] = defaultdict(list)
        self.static: set[str] = set()
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            # Time columns as plain integers (ns for sim_time): datetimes would lose the nanoseconds.
            table = pa.table({name: col.cast(pa.int64()) if pa.types.is_temporal(col.type) else col
                              for name, col in zip(batch.schema.names, batch.columns, strict=True)}).to_pylist()
            if chunk.is_static:
                self.static.add(chunk.entity_path)
            self.rows[chunk.entity_path] += table

    def column(self, entity: str, name: str) -> list:
        return [r[name] for r in self.rows[entity] if r.get(name) is not None]

    def timed(self, entity: str, timeline: str, name: str) -> list[tuple]:
        """(time, value) rows of ``entity`` that carry ``timeline``, sorted by time."""
        return sorted((r[timeline], r[name]) for r in self.rows[entity]
                      if r.get(timeline) is not None and r.get(name) is not None)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_listening(port: int, proc: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else "the run ended"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"nothing listened on 127.0.0.1:{port} within {timeout} s")
