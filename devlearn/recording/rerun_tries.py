"""A run's tries read back from its Rerun recording, for ``devlearn export``: each try's record
(``tries``: game, constraint, outcome, sample) of the recorded robot (a fleet's other bodies' tries
are left out: only the driver's robot's eyes are recorded) and the stereo pairs kept during it, each with the
head and arm readings in force when it was taken (the latest at its capture time, as the viewer
shows them). Read with Rerun's own reader (``rerun.chunk.RrdReader``: 0.41 has no local dataframe
query any more), one pass over the file; the modules that import rerun are these three."""

from __future__ import annotations

import json
import os
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

os.environ.setdefault("RUST_LOG", "off")  # as rerun_sink: the native core's own log lines off
from rerun.chunk import RrdReader  # noqa: E402

from devlearn.recording.rerun_sink import TRIES  # noqa: E402

# The fields of a try's record (RerunSink.end_try).
TRY_FIELDS = ("game", "constraint", "outcome", "sample")
EYES = ("left", "right")
STATE_JOINTS = (("head", "pan"), ("head", "tilt"), ("arm", "shoulder"), ("arm", "elbow"), ("arm", "wrist"),
                ("arm", "gripper"))


class RecordingError(Exception):
    """The recording cannot be exported (no tries in it, or its images do not pair up)."""


@dataclass(frozen=True)
class Frame:
    """One stereo pair: JPEG bytes of each eye, its capture time, the joint readings then."""

    sim_s: float
    left: bytes
    right: bytes
    state: tuple[float, ...]  # STATE_JOINTS, rad
    in_try: bool  # taken during the try (False: the last pair before it, for a try that kept none)


@dataclass
class Try:
    index: int  # the recording's try timeline
    game: str
    constraint: str
    outcome: str
    sample: dict
    end_s: float
    frames: list[Frame] = field(default_factory=list)


def _rows(batch: pa.RecordBatch) -> dict[str, list]:
    cols = {}
    for name, col in zip(batch.schema.names, batch.columns, strict=True):
        if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
            col = col.cast(pa.int64())  # nanoseconds, exactly
        cols[name] = col.to_pylist()
    return cols


def read_tries(path: str | os.PathLike) -> list[Try]:
    """Every try of the recording at ``path`` in try order, with its frames."""
    wanted_images = {f"/camera/{eye}/image": eye for eye in EYES}
    wanted_joints = {f"/joints/{g}/{j}": k for k, (g, j) in enumerate(STATE_JOINTS)}
    records: list[tuple] = []
    fields: dict[object, dict] = {}  # row id -> the try's record, merged over the chunks it is in
    images: dict[str, list[tuple]] = defaultdict(list)  # eye -> (sim_ns, row id, try, jpeg)
    readings: list[list[tuple]] = [[] for _ in STATE_JOINTS]  # (sim_ns, row id, value)
    for chunk in RrdReader(str(path)).stream():
        entity = chunk.entity_path
        if chunk.is_static or entity not in wanted_images and entity not in wanted_joints and entity != f"/{TRIES}":
            continue
        cols = _rows(chunk.to_record_batch())
        times, ids = cols.get("sim_time"), cols["rerun.controls.RowId"]
        if times is None:
            continue
        tries = cols.get("try", [None] * len(ids))
        if entity == f"/{TRIES}":
            # A record's fields may come in more than one chunk (Rerun splits a chunk by its columns,
            # and when depends on the batcher's timing): merged by row id.
            for i, t in enumerate(tries):
                row = fields.setdefault(ids[i], {"try": t, "time": times[i]})
                row.update({k: cols[k][i][0] for k in (*TRY_FIELDS, "robot") if k in cols and cols[k][i]})
        elif entity in wanted_images:
            blobs = cols["EncodedImage:blob"]
            for i, blob in enumerate(blobs):
                if blob:
                    images[wanted_images[entity]].append((times[i], ids[i], tries[i], bytes(blob[0])))
        else:
            for i, value in enumerate(cols["Scalars:scalars"]):
                if value:
                    readings[wanted_joints[entity]].append((times[i], ids[i], float(value[0])))
    for row in fields.values():
        if row.get("robot", 0) != 0:  # another body of a fleet: its eyes are not in this recording
            continue
        missing = [k for k in TRY_FIELDS if k not in row]
        if missing:
            raise RecordingError(f"try {row['try']}: its record has no {', '.join(missing)} (a damaged recording?)")
        records.append((row["try"], row["time"], row["game"], row["constraint"], row["outcome"],
                        json.loads(row["sample"])))
    if not records:
        raise RecordingError("no tries recorded (a recording made before devlearn logged them?)")
    joints = [sorted(r) for r in readings]
    joint_times = [np.array([r[0] for r in js], dtype=np.int64) for js in joints]

    def state_at(ns: int) -> tuple[float, ...]:
        out = []
        for js, ts in zip(joints, joint_times, strict=True):
            k = int(np.searchsorted(ts, ns, side="right")) - 1
            out.append(js[max(k, 0)][2] if js else float("nan"))
        return tuple(out)

    left, right = sorted(images["left"]), sorted(images["right"])
    if len(left) != len(right) or any(a[0] != b[0] or a[2] != b[2] for a, b in zip(left, right, strict=True)):
        raise RecordingError(f"the eyes' images do not pair up ({len(left)} left, {len(right)} right)")
    by_try: dict[int, list[Frame]] = defaultdict(list)
    for (ns, _, t, jl), (_, _, _, jr) in zip(left, right, strict=True):
        if t is not None:
            by_try[t].append(Frame(ns / 1e9, jl, jr, state_at(ns), True))
    pair_times = np.array([p[0] for p in left], dtype=np.int64)
    out = []
    for t, end_ns, game, constraint, outcome, sample in sorted(records, key=lambda r: r[0]):
        frames = by_try.get(t, [])
        if not frames:  # the eyes' last view before the try ended, as the viewer shows it
            k = int(np.searchsorted(pair_times, end_ns, side="right")) - 1
            if k < 0:
                raise RecordingError(f"try {t}: no stereo pair recorded before it ended")
            ns = int(pair_times[k])
            frames = [Frame(ns / 1e9, left[k][3], right[k][3], state_at(ns), False)]
        out.append(Try(t, game, constraint, outcome, sample, end_ns / 1e9, frames))
    return out
