"""The driver's experiment folder: what arrives from a node is written manifest-last, stale files go."""

import json

from devlearn.experiments.folder import ExperimentFolder


def test_a_snapshot_replaces_the_last_one_and_the_manifest_is_written_last(tmp_path, monkeypatch):
    folder = ExperimentFolder(tmp_path)
    order = []
    import devlearn.experiments.folder as mod

    real = mod.write_bytes_atomic
    monkeypatch.setattr(mod, "write_bytes_atomic", lambda p, d: (order.append(p.name), real(p, d))[1])
    first = {"config.json": b"{}", "checkpoint.json": json.dumps({"stage": 0}).encode(), "ckpt/R1-s0-a.npz": b"x"}
    folder.store("r", first, finished=False)
    assert order[-1] == "checkpoint.json" and folder.partial("r") == first and not folder.finished("r")
    order.clear()
    final = {"config.json": b"{}", "checkpoint.json": b"{}", "ckpt/R1-s4-b.npz": b"y", "report.json": b"{}"}
    folder.store("r", final, finished=True)
    assert order[-2:] == ["checkpoint.json", "report.json"]
    assert not (tmp_path / "runs" / "r" / "ckpt" / "R1-s0-a.npz").exists() and folder.finished("r")


def test_attempts_say_which_runs_failed_until_they_finish(tmp_path):
    folder = ExperimentFolder(tmp_path)
    folder.record_attempt("a", {"kind": "failed", "error": "boom", "node": "n1", "wall_s": 1.0})
    folder.record_attempt("b", {"kind": "finished", "error": None, "node": "n2", "wall_s": 2.0})
    assert folder.failures() == {"a": "boom"}
    folder.store("a", {"report.json": b"{}"}, finished=True)
    assert folder.failures() == {}
