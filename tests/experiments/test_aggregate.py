"""Aggregation over run folders: mean ± std [n] per group, and the paper's claims decided from them."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from devlearn.experiments.aggregate import claims, groups, load_runs, stats

sys.path.insert(0, str(Path(__file__).parent))
from exp_helpers import fake_run  # noqa: E402


def test_stats_are_mean_sample_std_and_n_ignoring_missing_values():
    assert stats([1.0, 3.0, None]) == {"mean": 2.0, "std": pytest.approx(np.sqrt(2)), "n": 2}
    assert stats([4]) == {"mean": 4.0, "std": 0.0, "n": 1} and stats([None]) == {"mean": None, "std": None, "n": 0}


@pytest.mark.parametrize(("dev_error", "dev_tries", "direct_tries", "in_samples"), [
    (0.01, 20, 20, True),     # lower error, no more tries: development helps in samples
    (0.03, 20, 40, False),    # higher error: it does not
    (0.01, 40, 20, None),     # lower error but more tries: this grid cannot say
])
def test_claims_in_epochs_and_in_samples(tmp_path, dev_error, dev_tries, direct_tries, in_samples):
    for seed in (0, 1):
        fake_run(tmp_path, f"developmental-s{seed}", "developmental", seed, dev_error + seed * 0.001, gap=0.005,
                 tries=dev_tries // 2)
        fake_run(tmp_path, f"direct-s{seed}", "direct", seed, 0.02, gap=0, tries=direct_tries)
    runs, meta, failures = load_runs(tmp_path)
    gs = groups(runs)
    assert meta is None and failures == {} and [(g["curriculum"], g["n"]) for g in gs] == [("developmental", 2),
                                                                                          ("direct", 2)]
    dev = gs[0]["metrics"]
    assert dev["near_body_test_error"] == {"mean": pytest.approx(dev_error + 0.0005),
                                           "std": pytest.approx(np.std([dev_error, dev_error + 0.001], ddof=1)),
                                           "n": 2}
    assert dev["hand_eye_epochs_below_0.05"] == {"mean": 2.0, "std": 0.0, "n": 2}
    assert gs[1]["metrics"]["hand_eye_epochs_below_0.05"]["n"] == 0  # a direct run has no hand-eye stage
    assert dev["reach_tries"]["mean"] == dev_tries and dev["near_body_test_below_0.1"]["mean"] == 0.5
    by_claim = {c["claim"].split(":")[0]: c for c in claims(gs)}
    # The developmental runs' own direct baseline ends 0.005 lower: Fig. 9 in epochs does not hold.
    assert by_claim["Fig. 9 in epochs"]["holds"] is False and by_claim["Fig. 9 in epochs"]["n"] == 2
    assert by_claim["Fig. 9 in samples"]["holds"] is in_samples
    assert by_claim["Fig. 4 after the release"]["holds"] is (dev_error < 0.02)



def test_a_run_whose_report_names_no_profile_still_gets_its_claims(tmp_path):
    """load_runs accepts ``"profile": null``; the claims name that setting instead of failing (a
    TypeError Hypothesis found in test_properties)."""
    fake_run(tmp_path, "developmental-s0", "developmental", 0, 0.02, gap=0.001, tries=5)
    fake_run(tmp_path, "direct-s0", "direct", 0, 0.03, gap=0.0, tries=9)
    for rel in ("developmental-s0", "direct-s0"):
        report = tmp_path / rel / "report.json"
        report.write_text(json.dumps({**json.loads(report.read_text()), "profile": None}))
    runs, _, _ = load_runs(tmp_path)
    assert {c["setting"] for c in claims(groups(runs))} == {"(no profile)"}

def test_report_of_a_numeric_sweep_writes_a_figure_per_swept_key(tmp_path):
    from devlearn.experiments.report import write_report

    jobs = []
    for phi in (0.01, 0.02):
        for curriculum in ("developmental", "direct"):
            run_id = f"{curriculum}-s0-lcas.phi={phi}"
            fake_run(tmp_path / "runs", run_id, curriculum, 0, 0.01 + phi, gap=0.001, tries=20)
            jobs.append({"id": run_id, "overrides": {"lcas.phi": phi}})
    (tmp_path / "experiment.json").write_text(json.dumps({"name": "sweep", "runs": jobs + [
        {"id": "direct-s1-lcas.phi=0.01", "overrides": {"lcas.phi": 0.01}}], "swept": {"lcas.phi": [0.01, 0.02]},
        "engine": {"name": "ray", "version": "x", "nodes": 1, "cpus": 2}}))
    (tmp_path / "attempts.json").write_text(json.dumps({"direct-s1-lcas.phi=0.01": {
        "result": "failed", "error": "LearningError: boom", "node": "n", "wall_s": 1.0}}))
    write_report(tmp_path)
    result = json.loads((tmp_path / "results.json").read_text())
    assert result["runs"] == {"total": 5, "finished": 4, "failed": 1}
    assert [(g["curriculum"], g["overrides"]) for g in result["groups"]] == [
        ("developmental", {"lcas.phi": 0.01}), ("direct", {"lcas.phi": 0.01}),
        ("developmental", {"lcas.phi": 0.02}), ("direct", {"lcas.phi": 0.02})]
    assert len(result["claims"]) == 3 * 2  # three claims per swept value
    for name in ("fig4", "fig5", "fig7", "fig9", "fig10", "sample_efficiency", "sweep_lcas.phi"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 5_000, name
    assert "`direct-s1-lcas.phi=0.01`: LearningError: boom" in (tmp_path / "results.md").read_text()
