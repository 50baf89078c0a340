"""One micro run (all five stages and the evaluation, ~30 s) whose recording the tests read back."""

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pyarrow as pa
import pytest

MICRO = str(Path(__file__).with_name("micro.toml"))


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn.cli", *args]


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


@pytest.fixture(scope="session")
def micro_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("micro") / "run"
    done = subprocess.run(cli("--backend", "sim", "--profile", MICRO, "--out", str(out)), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return {"dir": out, "report": json.loads((out / "report.json").read_text()), "stderr": done.stderr,
            "stdout": done.stdout}


@pytest.fixture(scope="session")
def recording(micro_run):
    return Recording(micro_run["dir"] / "recording.rrd")
