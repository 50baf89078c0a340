import json

import numpy as np
import pytest

import devlearn.runs.checkpoint as ck
from devlearn.learning.rbf import RBFNetwork
from devlearn.runs.checkpoint import (
    CheckpointError,
    CheckpointStore,
    config_fingerprint,
    save_npz_atomic,
    write_bytes_atomic,
    write_json_atomic,
)


def test_atomic_writes_replace_whole_files(tmp_path):
    p = tmp_path / "sub" / "a.bin"
    write_bytes_atomic(p, b"one")
    write_bytes_atomic(p, b"two")
    assert p.read_bytes() == b"two"
    write_json_atomic(tmp_path / "b.json", {"z": 1, "a": [1.5]})
    assert json.loads((tmp_path / "b.json").read_text()) == {"a": [1.5], "z": 1}
    save_npz_atomic(tmp_path / "c.npz", x=np.arange(3))
    with np.load(tmp_path / "c.npz") as z:
        np.testing.assert_array_equal(z["x"], [0, 1, 2])
    assert sorted(f.name for f in tmp_path.rglob("*") if f.is_file()) == ["a.bin", "b.json", "c.npz"]


def test_failed_write_keeps_old_file_and_leaves_no_temp(tmp_path, monkeypatch):
    p = tmp_path / "a.json"
    write_json_atomic(p, {"v": 1})

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(ck.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_json_atomic(p, {"v": 2})
    assert json.loads(p.read_text()) == {"v": 1}
    assert [f.name for f in tmp_path.iterdir()] == ["a.json"]


def test_fingerprint_ignores_key_order():
    assert config_fingerprint({"a": 1, "b": [1, 2]}) == config_fingerprint({"b": [1, 2], "a": 1})
    assert config_fingerprint({"a": 1}) != config_fingerprint({"a": 2})


def _net(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.random((50, 3))
    net = RBFNetwork(6, 0.5, 0.1, seed)
    net.fit(X, X[:, :2] ** 2, 2)
    return net, X


def test_round_trip_with_network(tmp_path):
    store = CheckpointStore(tmp_path)
    assert not store.exists()
    net, X = _net()
    fp = config_fingerprint({"profile": "quick"})
    results = [{"name": "visual_resolution", "epochs": 20, "saturated": True}]
    store.save(2, fp, results, {"R1": net.state_dict(), "pool": {"P": X}}, extra={"seed": 0})
    cp = CheckpointStore(tmp_path).load(fp)
    assert cp.stage == 2 and cp.results == results and cp.extra == {"seed": 0}
    np.testing.assert_array_equal(cp.arrays["pool"]["P"], X)
    back = RBFNetwork.from_state_dict(cp.arrays["R1"])
    np.testing.assert_array_equal(back.predict(X), net.predict(X))


def test_kill_between_writes_leaves_previous_checkpoint_valid(tmp_path, monkeypatch):
    store = CheckpointStore(tmp_path)
    fp = "f" * 64
    store.save(0, fp, [{"stage": 0}], {"R1": {"w": np.zeros(3)}, "pool": {"P": np.ones(2)}})
    real = ck.save_npz_atomic
    calls = []

    def dies_on_second(path, **arrays):
        calls.append(path)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the process is stopped after one of the two array files
        return real(path, **arrays)

    monkeypatch.setattr(ck, "save_npz_atomic", dies_on_second)
    with pytest.raises(KeyboardInterrupt):
        store.save(1, fp, [{"stage": 0}, {"stage": 1}], {"R1": {"w": np.ones(3)}, "pool": {"P": np.zeros(2)}})
    cp = CheckpointStore(tmp_path).load(fp)
    assert cp.stage == 0
    np.testing.assert_array_equal(cp.arrays["R1"]["w"], np.zeros(3))
    np.testing.assert_array_equal(cp.arrays["pool"]["P"], np.ones(2))
    monkeypatch.setattr(ck, "save_npz_atomic", real)
    store.save(1, fp, [{"stage": 0}, {"stage": 1}], {"R1": {"w": np.ones(3)}})
    assert store.load(fp).stage == 1
    # Files of older checkpoints (and of the interrupted save) are cleaned up.
    assert len(list((tmp_path / "ckpt").glob("*.npz"))) == 1


def test_resaving_the_same_stage_never_touches_the_referenced_file(tmp_path):
    store = CheckpointStore(tmp_path)
    store.save(1, "a", [], {"R1": {"w": np.zeros(2)}})
    first = json.loads(store.manifest_path.read_text())["files"]["R1"]["path"]
    store.save(1, "a", [], {"R1": {"w": np.ones(2)}})
    second = json.loads(store.manifest_path.read_text())["files"]["R1"]["path"]
    assert first != second


def test_mismatched_fingerprint_rejected(tmp_path):
    store = CheckpointStore(tmp_path)
    store.save(0, config_fingerprint({"a": 1}), [])
    with pytest.raises(CheckpointError, match=rf"{tmp_path}.*fingerprint.*config changed"):
        store.load(config_fingerprint({"a": 2}))
    assert issubclass(CheckpointError, ValueError)


def test_missing_corrupt_and_foreign_checkpoints_rejected(tmp_path):
    store = CheckpointStore(tmp_path)
    with pytest.raises(CheckpointError, match="nothing to resume"):
        store.load()
    store.save(0, "fp", [], {"R1": {"w": np.zeros(3)}})
    npz = next((tmp_path / "ckpt").glob("*.npz"))
    npz.write_bytes(npz.read_bytes()[:20])
    with pytest.raises(CheckpointError, match="checksum"):
        store.load("fp")
    npz.unlink()
    with pytest.raises(CheckpointError, match=r"R1-s0-.*missing"):
        store.load("fp")
    store.manifest_path.write_text("{not json")
    with pytest.raises(CheckpointError, match="unreadable"):
        store.load()
    store.manifest_path.write_text('{"some": "other tool"}')
    with pytest.raises(CheckpointError, match="not a devlearn checkpoint"):
        store.load()


def test_atomic_files_respect_the_umask(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "a.json", {})
        os.umask(0o077)
        write_json_atomic(tmp_path / "b.json", {})
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.json").stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize("edit, expected", [
    (lambda m: m.update(stage="one"), "stage missing or not an integer"),
    (lambda m: m.update(stage=-2), "negative"),
    (lambda m: m.update(results={}), "results missing or not a list"),
    (lambda m: m["files"]["R1"].update(path="../../elsewhere.npz"), "expected a ckpt/"),
    (lambda m: m.update(extra=[]), "extra must be an object"),
])
def test_manifest_of_the_wrong_shape_is_refused(tmp_path, edit, expected):
    store = CheckpointStore(tmp_path)
    store.save(0, "fp", [{}], {"R1": {"w": np.zeros(3)}})
    manifest = json.loads(store.manifest_path.read_text())
    edit(manifest)
    store.manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match=expected):
        store.load("fp")


def test_an_array_file_that_is_not_a_zip_is_refused_even_with_a_matching_checksum(tmp_path):
    store = CheckpointStore(tmp_path)
    store.save(0, "fp", [{}], {"R1": {"w": np.zeros(3)}})
    manifest = json.loads(store.manifest_path.read_text())
    npz = tmp_path / manifest["files"]["R1"]["path"]
    npz.write_bytes(b"PK\x03\x04 broken")
    manifest["files"]["R1"]["sha256"] = ck._sha256(npz)
    store.manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match="unreadable"):
        store.load("fp")
