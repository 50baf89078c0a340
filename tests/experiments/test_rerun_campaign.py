"""Kept campaign runs made again on today's code (benchmarks/rerun_campaign.py): the same run gives
the same report, and the first field that differs is named when one does."""

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[2]))  # benchmarks/ is a folder of the checkout, not installed
from benchmarks import rerun_campaign, results  # noqa: E402
from benchmarks.rerun_campaign import computed, first_difference  # noqa: E402  (devlearn.app.run's)

MICRO = Path(__file__).parent / "micro.toml"


def test_the_first_difference_is_named_with_both_values_and_times_are_not_compared():
    kept = {"wall_s": 5.0, "devlearn": {"commit": "a"}, "stages": [{"G": [0.3, 0.2], "wall_s": 1.0}],
            "networks": {"R1": {"test_error": 0.01}}}
    same = {"wall_s": 9.0, "devlearn": {"commit": "b"}, "stages": [{"G": [0.3, 0.2], "wall_s": 3.0}],
            "networks": {"R1": {"test_error": 0.01}}}
    assert first_difference(computed(kept), computed(same)) is None
    same["stages"][0]["G"][1] = 0.25
    assert first_difference(computed(kept), computed(same)) == "stages[0].G[1]: 0.2 then, 0.25 now"
    same["stages"][0]["G"].append(0.1)
    assert first_difference(computed(kept), computed(same)) == "stages[0].G: [0.3, 0.2] then, [0.3, 0.25, 0.1] now"
    assert first_difference({"a": 1}, {"b": 1}) == "a: 1 then, None now"


def test_a_run_made_again_reports_the_same(tmp_path, monkeypatch):
    kept = tmp_path / "campaign" / "developmental-s0"
    made = subprocess.run([sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", str(MICRO),
                           "--seed", "0", "--rerun", "off", "--out", str(kept)], capture_output=True, text=True)
    assert made.returncode == 0, made.stderr[-2000:]
    monkeypatch.setattr(results, "SECTIONS", tmp_path / "results")
    monkeypatch.setattr(results, "INDEX", tmp_path / "results.md")
    assert rerun_campaign.main([str(kept)]) == 0
    page = (tmp_path / "results" / "campaign-rerun.md").read_text()
    error = json.loads((kept / "report.json").read_text())["networks"]["R1"]["test_error"]
    assert "**1 of 1** report the same" in page
    assert f"| {error:.6f} / {error:.6f} | yes | - |" in page
