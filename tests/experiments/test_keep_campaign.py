"""Keeping a campaign in the repository (benchmarks/keep_campaign.py): finished runs without their
checkpoints, half-finished ones as their last checkpoint names them, and never a torn checkpoint."""

import hashlib
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[2]))  # benchmarks/ is a folder of the checkout, not installed
from exp_helpers import fake_run  # noqa: E402

from benchmarks import keep_campaign  # noqa: E402


def checkpoint(run: Path, stage: int, data: bytes) -> None:
    (run / "ckpt").mkdir(parents=True, exist_ok=True)
    (run / "ckpt" / f"R1-s{stage}.npz").write_bytes(data)
    (run / "checkpoint.json").write_text(json.dumps({"stage": stage, "files": {"R1": {
        "path": f"ckpt/R1-s{stage}.npz", "sha256": hashlib.sha256(data).hexdigest()}}}))
    (run / "config.json").write_text("{}")


def test_finished_runs_are_kept_without_checkpoints_and_half_finished_ones_with_theirs(tmp_path, monkeypatch):
    monkeypatch.setattr(keep_campaign, "DEST", tmp_path / "kept")
    source = tmp_path / "campaign"
    ids = ["developmental-s0", "developmental-s1", "direct-s0"]
    (source / "runs").mkdir(parents=True)
    (source / "experiment.json").write_text(json.dumps({
        "name": "campaign-p", "profile": "p", "code": {"commit": "abc"},
        "runs": [{"id": i, "overrides": {}} for i in ids]}))
    fake_run(source / "runs", "developmental-s0", "developmental", 0, 0.02, gap=0, tries=10)
    checkpoint(source / "runs" / "developmental-s0", 4, b"finished run's last checkpoint")
    checkpoint(source / "runs" / "developmental-s1", 3, b"stage 3")

    kept = keep_campaign.keep(source)
    assert (kept / "runs" / "developmental-s0" / "report.json").is_file()
    assert not (kept / "runs" / "developmental-s0" / "checkpoint.json").exists()
    half = kept / "runs" / "developmental-s1"
    assert (half / "ckpt" / "R1-s3.npz").read_bytes() == b"stage 3" and (half / "config.json").is_file()
    assert "| `p` | `campaign-p` | abc | 1 of 3 | developmental-s1, direct-s0 |" in (
        tmp_path / "kept" / "README.md").read_text()

    # Its next checkpoint replaces the kept one; a torn one (being written) is refused.
    (source / "runs" / "developmental-s1" / "ckpt" / "R1-s3.npz").unlink()
    checkpoint(source / "runs" / "developmental-s1", 4, b"stage 4")
    keep_campaign.keep(source)
    assert sorted(p.name for p in (half / "ckpt").iterdir()) == ["R1-s4.npz"]
    (source / "runs" / "developmental-s1" / "ckpt" / "R1-s4.npz").write_bytes(b"half writ")
    with pytest.raises(SystemExit, match="R1-s4.npz is not the file its checkpoint names"):
        keep_campaign.keep(source)
    assert (half / "ckpt" / "R1-s4.npz").read_bytes() == b"stage 4"  # the kept one is untouched

    # Once it finishes, its kept checkpoint goes.
    checkpoint(source / "runs" / "developmental-s1", 4, b"stage 4")
    fake_run(source / "runs", "developmental-s1-done", "developmental", 1, 0.02, gap=0, tries=10)
    (source / "runs" / "developmental-s1-done" / "report.json").rename(
        source / "runs" / "developmental-s1" / "report.json")
    keep_campaign.keep(source)
    assert (half / "report.json").is_file() and not (half / "checkpoint.json").exists()
    assert not (half / "ckpt" / "R1-s4.npz").exists()
