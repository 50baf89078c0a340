"""`devlearn export RUN --format lerobot`: the micro run's tries as a LeRobot v2.1 dataset, read back
with pyarrow and checked against the format and against what the run itself counted."""

import json
from collections import Counter

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from devlearn.app.cli import main

INFO_KEYS = {"codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "total_videos",
             "total_chunks", "chunks_size", "fps", "splits", "data_path", "video_path", "features"}
DEFAULT_FEATURES = {"timestamp", "frame_index", "episode_index", "index", "task_index"}


@pytest.fixture(scope="module")
def dataset(micro_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "lerobot"
    assert main(["export", str(micro_run["dir"]), "--format", "lerobot", "--out", str(out)]) == 0
    meta = out / "meta"
    jsonl = {name: [json.loads(line) for line in (meta / f"{name}.jsonl").read_text().splitlines()]
             for name in ("episodes", "tasks", "episodes_stats")}
    return {"root": out, "info": json.loads((meta / "info.json").read_text()), **jsonl}


def test_info_is_v2_1(dataset):
    info = dataset["info"]
    assert INFO_KEYS <= set(info)
    assert info["codebase_version"] == "v2.1" and isinstance(info["fps"], int) and info["fps"] > 0
    assert DEFAULT_FEATURES <= set(info["features"])
    for spec in info["features"].values():
        assert {"dtype", "shape", "names"} <= set(spec)
    assert info["features"]["observation.images.left"]["dtype"] == "image"
    assert info["total_episodes"] == len(dataset["episodes"]) == len(dataset["episodes_stats"])
    assert info["total_frames"] == sum(e["length"] for e in dataset["episodes"])
    assert info["total_tasks"] == len(dataset["tasks"])
    assert info["splits"] == {"train": f"0:{info['total_episodes']}"}


def test_one_episode_per_try_the_run_counted(dataset, micro_run):
    report = micro_run["report"]
    tries = sum(s["tries"] for s in report["stages"] if s.get("tries") is not None)
    trials = sum(e["trials"] for e in report["evaluation"].values())
    assert dataset["info"]["total_episodes"] == tries + trials
    episodes = dataset["episodes"]
    assert [e["try"] for e in episodes] == list(range(1, len(episodes) + 1))
    samples = Counter(e["game"] for e in episodes if e["outcome"] == "sample")
    for game in ("hand_eye", "near_body", "mobile"):
        with np.load(micro_run["dir"] / "pools" / f"{game}.npz") as pool:
            assert samples[game] == len(pool["inputs"])
    walk = next(e for e in episodes if e["game"] == "mobile" and e["outcome"] == "sample")
    assert {"PA", "MA", "P_end"} <= set(walk["sample"]) and len(walk["sample"]["MA"]) == 2
    babble = next(e for e in episodes if e["game"] == "hand_eye")
    assert babble["constraint"] == "shoulder_elbow" and babble["stage"] == 3 and len(babble["sample"]["P"]) == 3


def test_every_episode_file_matches_its_metadata(dataset):
    info, root = dataset["info"], dataset["root"]
    tasks = {t["task"]: t["task_index"] for t in dataset["tasks"]}
    features = info["features"]
    height, width, _ = features["observation.images.left"]["shape"]
    index = 0
    for ep in dataset["episodes"]:
        i = ep["episode_index"]
        path = root / info["data_path"].format(episode_chunk=i // info["chunks_size"], episode_index=i)
        table = pq.read_table(path)
        assert set(table.column_names) == set(features)
        n = ep["length"]
        assert table.num_rows == n > 0
        cols = table.to_pydict()
        assert cols["frame_index"] == list(range(n)) and cols["episode_index"] == [i] * n
        assert cols["index"] == list(range(index, index + n))
        assert cols["task_index"] == [tasks[ep["tasks"][0]]] * n
        assert np.allclose(cols["timestamp"], np.arange(n) / info["fps"], atol=1e-6)
        assert cols["next.done"] == [False] * (n - 1) + [True]
        assert len(cols["observation.state"][0]) == features["observation.state"]["shape"][0]
        assert all(np.isfinite(cols["observation.state"]).ravel())
        for key in ("observation.images.left", "observation.images.right"):
            img = cv2.imdecode(np.frombuffer(cols[key][0]["bytes"], np.uint8), cv2.IMREAD_COLOR)
            assert img.shape == (height, width, 3)
        index += n
    assert index == info["total_frames"]


def test_stats_cover_every_feature(dataset):
    features = dataset["info"]["features"]
    for ep, stats in zip(dataset["episodes"], dataset["episodes_stats"], strict=True):
        assert stats["episode_index"] == ep["episode_index"]
        assert set(stats["stats"]) == set(features)
        left = stats["stats"]["observation.images.left"]
        assert np.array(left["mean"]).shape == (3, 1, 1) and 0 <= np.min(left["min"]) <= np.max(left["max"]) <= 1
        assert stats["stats"]["frame_index"]["count"] == [ep["length"]]


def test_bad_input_is_one_line_and_exit_2(micro_run, tmp_path, capsys):
    run = str(micro_run["dir"])
    no_recording = tmp_path / "bare"
    no_recording.mkdir()
    (no_recording / "config.json").write_text((micro_run["dir"] / "config.json").read_text())
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    cases = {"not a devlearn run folder": [str(tmp_path), "--out", str(tmp_path / "a")],
             "no recording.rrd": [str(no_recording), "--out", str(tmp_path / "b")],
             "not an empty folder": [run, "--out", str(full)]}
    for says, args in cases.items():
        assert main(["export", *args, "--format", "lerobot"]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err
    assert (full / "keep.txt").read_text() == "mine" and not (tmp_path / "a").exists()
    with pytest.raises(SystemExit) as exit_:
        main(["export", run, "--format", "rlds", "--out", str(tmp_path / "c")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "invalid choice: 'rlds'" in err and "\n" not in err


def test_a_try_record_split_over_chunks_by_its_columns_reads_the_same(micro_run, monkeypatch):
    """Rerun may split a chunk by its columns (how depends on the batcher's timing: it happened to the
    micro run's recording on a loaded machine); the reader merges a record's columns by row id."""
    import devlearn.recording.rerun_tries as rt

    path = micro_run["dir"] / "recording.rrd"
    whole = rt.read_tries(path)
    real = rt.RrdReader

    class Part:
        def __init__(self, chunk, keep):
            self.entity_path, self.is_static, self._chunk, self._keep = chunk.entity_path, chunk.is_static, chunk, keep

        def to_record_batch(self):
            batch = self._chunk.to_record_batch()
            return batch.select([n for n in batch.schema.names if n not in self._keep])

    class Splitting:
        def __init__(self, p):
            self.reader = real(p)

        def stream(self):
            for chunk in self.reader.stream():
                if chunk.entity_path == f"/{rt.TRIES}":
                    yield Part(chunk, {"sample"})
                    yield Part(chunk, {"game", "constraint", "outcome"})
                else:
                    yield chunk

    monkeypatch.setattr(rt, "RrdReader", Splitting)
    assert rt.read_tries(path) == whole
