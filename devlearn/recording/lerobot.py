"""A run's tries as a LeRobot dataset, format v2.1 (docs/export.md): one episode per try, one
frame per stereo pair kept in the recording, written with pyarrow.

Layout: ``meta/info.json`` (version, fps, features, totals, path templates), ``meta/tasks.jsonl``
(one task per game), ``meta/episodes.jsonl`` (each episode's task, length and the try's stage,
constraint, outcome and sample), ``meta/episodes_stats.jsonl`` (per-episode feature statistics,
which v2.1 added), ``data/chunk-NNN/episode_NNNNNN.parquet``. The images are the recording's own
JPEG bytes, stored as the Hugging Face ``Image`` feature stores them (a struct of bytes and path)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from devlearn.learning.lcas import STAGES
from devlearn.recording.rerun_tries import STATE_JOINTS, Try

CODEBASE_VERSION = "v2.1"
CHUNKS_SIZE = 1000
# Frames are stereo pairs at irregular robot times; LeRobot wants timestamps of frame_index / fps
# within an episode, so they are nominal and the true capture time is the sim_time feature.
FPS = 10
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
# game -> (task, stage): the stage is the LCAS stage the try belongs to (1..5), 0 for the evaluation.
GAMES = {
    "hand_eye": ("hand-eye babbling", 3),
    "near_body": ("put the toy down near the body and pick it up", 4),
    "mobile": ("walk at random until a toy beyond reach comes into reach", 5),
    "evaluation_near_body": ("pick up the toy near the body", 0),
    "evaluation_mobile": ("reach and pick up the toy beyond reach", 0),
}
STAGE_NAMES = {i + 1: c.ability for i, c in enumerate(STAGES)} | {0: "evaluation"}
# A try that gave what it was played for: a sample, or a toy picked up in an evaluation trial.
SUCCESSES = ("sample", "success")
STATE_NAMES = [f"{group}.{joint}" for group, joint in STATE_JOINTS]
IMAGE_KEYS = ("observation.images.left", "observation.images.right")


def features(height: int, width: int) -> dict:
    """info.json's features: dtype, shape and names of every column of an episode file."""
    image = {"dtype": "image", "shape": [height, width, 3], "names": ["height", "width", "channel"]}
    vector = {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": STATE_NAMES}
    one = {"shape": [1], "names": None}
    return {
        IMAGE_KEYS[0]: image, IMAGE_KEYS[1]: dict(image),
        "observation.state": vector,
        "action": dict(vector),
        "sim_time": {"dtype": "float64", **one},
        "stage": {"dtype": "int64", **one},
        "image_in_try": {"dtype": "bool", **one},
        "next.done": {"dtype": "bool", **one},
        "next.success": {"dtype": "bool", **one},
        "timestamp": {"dtype": "float32", **one},
        "frame_index": {"dtype": "int64", **one},
        "episode_index": {"dtype": "int64", **one},
        "index": {"dtype": "int64", **one},
        "task_index": {"dtype": "int64", **one},
    }


def _hf_feature(spec: dict) -> dict:
    """The Hugging Face ``datasets`` feature of a column (the parquet's own metadata, which is how
    a loader knows the image structs are images)."""
    if spec["dtype"] == "image":
        return {"_type": "Image"}
    value = {"dtype": spec["dtype"], "_type": "Value"}
    if spec["shape"] == [1]:
        return value
    return {"feature": value, "length": spec["shape"][0], "_type": "Sequence"}


def _arrow_type(spec: dict) -> pa.DataType:
    if spec["dtype"] == "image":
        return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    scalar = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}[spec["dtype"]]
    return scalar if spec["shape"] == [1] else pa.list_(scalar, spec["shape"][0])


def _episode_columns(tr: Try, episode: int, first_index: int, task: int) -> dict[str, list]:
    n = len(tr.frames)
    states = [list(f.state) for f in tr.frames]
    # The robot's commands are not recorded: the action of a frame is the state it went on to
    # (the next frame's readings; the last frame's own).
    actions = states[1:] + states[-1:]
    success = tr.outcome in SUCCESSES
    return {
        IMAGE_KEYS[0]: [{"bytes": f.left, "path": None} for f in tr.frames],
        IMAGE_KEYS[1]: [{"bytes": f.right, "path": None} for f in tr.frames],
        "observation.state": states,
        "action": actions,
        "sim_time": [f.sim_s for f in tr.frames],
        "stage": [GAMES[tr.game][1]] * n,
        "image_in_try": [f.in_try for f in tr.frames],
        "next.done": [i == n - 1 for i in range(n)],
        "next.success": [success] * n,
        "timestamp": [i / FPS for i in range(n)],
        "frame_index": list(range(n)),
        "episode_index": [episode] * n,
        "index": list(range(first_index, first_index + n)),
        "task_index": [task] * n,
    }


def _stats(values: np.ndarray) -> dict:
    values = values.astype(np.float64).reshape(len(values), -1)
    return {"min": values.min(0).tolist(), "max": values.max(0).tolist(), "mean": values.mean(0).tolist(),
            "std": values.std(0).tolist(), "count": [len(values)]}


def _image_stats(jpegs: Sequence[bytes]) -> dict:
    """Per channel (RGB) over every pixel of every frame, scaled to [0, 1], shaped (3, 1, 1) as
    LeRobot keeps image statistics."""
    bgr = np.stack([cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR) for j in jpegs])
    # One contiguous row per channel, RGB: reducing along rows is 10x faster than down columns.
    channels = np.ascontiguousarray(bgr.reshape(-1, 3)[:, ::-1].T)
    mean = channels.mean(axis=1, dtype=np.float64)
    std = np.sqrt(np.maximum(np.mean(np.square(channels, dtype=np.float32), axis=1, dtype=np.float64) - mean ** 2, 0))

    def shaped(v: np.ndarray) -> list:
        return (np.asarray(v, dtype=np.float64) / 255.0)[:, None, None].tolist()

    return {"min": shaped(channels.min(axis=1)), "max": shaped(channels.max(axis=1)), "mean": shaped(mean),
            "std": shaped(std), "count": [len(jpegs)]}


def _image_size(jpeg: bytes) -> tuple[int, int]:
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    return img.shape[0], img.shape[1]


def write_lerobot(tries: Sequence[Try], out: Path, robot_type: str) -> dict:
    """Write the dataset into the empty folder ``out``; returns its info.json."""
    height, width = _image_size(tries[0].frames[0].left)
    feats = features(height, width)
    schema = pa.schema([(k, _arrow_type(v)) for k, v in feats.items()],
                       metadata={"huggingface": json.dumps({"info": {"features": {
                           k: _hf_feature(v) for k, v in feats.items()}}})})
    tasks = sorted({GAMES[t.game][0] for t in tries}, key=lambda task: [g[0] for g in GAMES.values()].index(task))
    task_index = {task: i for i, task in enumerate(tasks)}
    (out / "meta").mkdir(parents=True)
    episodes, stats, total = [], [], 0
    for episode, tr in enumerate(tries):
        sizes = {_image_size(f.left) for f in tr.frames} | {_image_size(f.right) for f in tr.frames}
        if sizes != {(height, width)}:
            raise ValueError(f"try {tr.index}: images of {sorted(sizes)}, the dataset's are {(height, width)}")
        task = GAMES[tr.game][0]
        cols = _episode_columns(tr, episode, total, task_index[task])
        path = out / DATA_PATH.format(episode_chunk=episode // CHUNKS_SIZE, episode_index=episode)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(cols, schema=schema), path)
        stage = GAMES[tr.game][1]
        episodes.append({"episode_index": episode, "tasks": [task], "length": len(tr.frames),
                         "try": tr.index, "game": tr.game, "stage": stage, "stage_name": STAGE_NAMES[stage],
                         "constraint": tr.constraint, "outcome": tr.outcome, "sample": tr.sample})
        stats.append({"episode_index": episode, "stats": {
            key: _image_stats([b["bytes"] for b in cols[key]]) if key in IMAGE_KEYS else _stats(np.array(cols[key]))
            for key in feats}})
        total += len(tr.frames)
    chunks = (len(tries) + CHUNKS_SIZE - 1) // CHUNKS_SIZE
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type,
        "total_episodes": len(tries), "total_frames": total, "total_tasks": len(tasks), "total_videos": 0,
        "total_chunks": chunks, "chunks_size": CHUNKS_SIZE, "fps": FPS,
        "splits": {"train": f"0:{len(tries)}"}, "data_path": DATA_PATH, "video_path": None, "features": feats,
    }
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
    for name, rows in (("tasks", [{"task_index": i, "task": t} for i, t in enumerate(tasks)]),
                       ("episodes", episodes), ("episodes_stats", stats)):
        (out / "meta" / f"{name}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return info
