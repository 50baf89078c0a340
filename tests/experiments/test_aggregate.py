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


SEEDS = range(6)


@pytest.mark.parametrize(("dev_error", "dev_tries", "direct_tries", "in_samples", "after_release"), [
    (0.01, 20, 20, "yes", "yes"),              # lower error, no more tries: development helps in samples
    (0.03, 20, 20, "no", "no"),                # higher error: it does not
    (0.01, 40, 20, "undecided", "yes"),        # lower error but significantly more tries: cannot say
    (0.02, 20, 20, "undecided", "undecided"),  # the same error: within noise
])
def test_claims_are_decided_by_a_test_in_the_papers_direction(tmp_path, dev_error, dev_tries, direct_tries,
                                                             in_samples, after_release):
    for seed in SEEDS:  # a spread over seeds, as real runs have
        fake_run(tmp_path, f"developmental-s{seed}", "developmental", seed, dev_error + seed * 0.001,
                 gap=0.005 + seed * 0.0005, tries=dev_tries // 2 + seed % 2)
        fake_run(tmp_path, f"direct-s{seed}", "direct", seed, 0.02 + seed * 0.001, gap=0, tries=direct_tries + seed % 2)
    runs, meta, failures = load_runs(tmp_path)
    gs = groups(runs)
    assert meta is None and failures == {} and [(g["curriculum"], g["n"]) for g in gs] == [("developmental", 6),
                                                                                          ("direct", 6)]
    dev = gs[0]["metrics"]
    errors = [dev_error + seed * 0.001 for seed in SEEDS]
    assert dev["near_body_test_error"] == {"mean": pytest.approx(np.mean(errors)),
                                           "std": pytest.approx(np.std(errors, ddof=1)), "n": 6}
    assert dev["hand_eye_epochs_below_0.05"] == {"mean": 2.0, "std": 0.0, "n": 6}
    assert gs[1]["metrics"]["hand_eye_epochs_below_0.05"]["n"] == 0  # a direct run has no hand-eye stage
    by_claim = {c["claim"].split(":")[0]: c for c in claims(gs)}
    # The developmental runs' own direct baseline ends 0.005-0.0075 lower: significantly against the paper.
    epochs = by_claim["Fig. 9 in epochs"]
    assert epochs["holds"] == "no" and epochs["n"] == 6 and epochs["test"].startswith("one-sample t-test")
    assert epochs["ci95"][0] > 0 and epochs["p_value"] < 0.05
    assert by_claim["Fig. 9 in samples"]["holds"] == in_samples
    release = by_claim["Fig. 4 after the release"]
    assert release["holds"] == after_release and release["test"].startswith("Welch")
    assert release["effect"] == pytest.approx(dev_error - 0.02, abs=1e-12)
    assert release["ci95"][0] <= release["effect"] <= release["ci95"][1]
    assert set(release["groups"]) == {"developmental", "direct"} and release["groups"]["direct"]["n"] == 6


@pytest.mark.parametrize("train, holds", [
    (0.06, "yes"),         # within 0.06 ± 0.01, significantly
    (0.013, "no"),         # its interval wholly below 0.05: our training error converges elsewhere
    (0.051, "undecided"),  # near the margin: the interval straddles it
])
def test_the_papers_numbers_are_claims_with_a_test(tmp_path, train, holds):
    for seed in SEEDS:
        fake_run(tmp_path, f"developmental-s{seed}", "developmental", seed, 0.02 + seed * 0.001, gap=0.005,
                 tries=10, train_error=train + (seed - 2.5) * 0.001)
        fake_run(tmp_path, f"direct-s{seed}", "direct", seed, 0.12 + seed * 0.001, gap=0, tries=10)
    by = {(c["claim"].split(" (")[0], c["setting"]): c for c in claims(groups(load_runs(tmp_path)[0]))}
    converges = by["Fig. 4: R1's near-body training error converges to about 0.06", "p, developmental"]
    assert converges["holds"] == holds and converges["test"] == "two one-sided t-tests, 0.06 margin ±0.01"
    assert converges["effect"] == pytest.approx(train - 0.06) and converges["n"] == len(SEEDS)
    assert ("Fig. 4: R1's near-body training error converges to about 0.06", "p, direct") not in by  # none saved
    success = "Fig. 5: R1's near-body test error is below 0.1, the paper's line of a successful grasp"
    assert by[success, "p, developmental"]["holds"] == "yes"  # 0.020-0.025
    assert by[success, "p, direct"]["holds"] == "no"  # 0.120-0.125: significantly above the line
    assert by[success, "p, direct"]["test"] == "one-sample t-test against 0.1 (two-sided)"
    hand_eye = by["Fig. 4: hand-eye R1 is learned", "p, developmental"]
    assert hand_eye["holds"] == "yes" and hand_eye["ours"] == "0.0325 ± 0.0019 [6]"
    assert ("Fig. 4: hand-eye R1 is learned", "p, direct") not in by  # a direct run has no hand-eye stage


def test_one_run_per_group_is_undecided_whatever_its_difference():
    from devlearn.experiments.significance import against_zero, difference

    assert difference([0.01], [0.5], ("a", "b"))["holds"] == "undecided"
    one = against_zero([-3.0])
    assert one["holds"] == "undecided" and one["p_value"] is None and one["effect"] == -3.0


def test_holm_adjusts_a_family_and_skips_tests_not_made():
    from devlearn.experiments.significance import holm

    # Sorted 0.01, 0.02, 0.04 of three tests: 3 x 0.01, max(0.03, 2 x 0.02), max(0.04, 1 x 0.04).
    adjusted = holm([0.04, None, 0.01, 0.02])
    assert adjusted[1] is None and [adjusted[i] for i in (0, 2, 3)] == pytest.approx([0.04, 0.03, 0.04])
    assert holm([0.5, 0.9]) == [1.0, 1.0] and holm([]) == []


def test_a_run_whose_report_names_no_profile_still_gets_its_claims(tmp_path):
    """load_runs accepts ``"profile": null``; the claims name that setting instead of failing (a
    TypeError Hypothesis found in test_properties)."""
    fake_run(tmp_path, "developmental-s0", "developmental", 0, 0.02, gap=0.001, tries=5)
    fake_run(tmp_path, "direct-s0", "direct", 0, 0.03, gap=0.0, tries=9)
    for rel in ("developmental-s0", "direct-s0"):
        report = tmp_path / rel / "report.json"
        report.write_text(json.dumps({**json.loads(report.read_text()), "profile": None}))
    runs, _, _ = load_runs(tmp_path)
    assert {c["setting"].split(",")[0] for c in claims(groups(runs))} == {"(no profile)"}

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
    # Per swept value: four claims comparing the curricula (no "then close": no run has 2,000 epochs),
    # three (Figs. 7 and 10) per curriculum, and the paper's numbers: the test error's (both) and
    # hand-eye's (developmental; these runs saved no training error).
    assert len(result["claims"]) == (4 + 2 * 3 + 3) * 2
    assert all(c["holds"] == "undecided" for c in result["claims"])  # one run per group decides nothing
    for name in ("fig4", "fig5", "fig7", "fig9", "fig10", "sample_efficiency", "sweep_lcas.phi"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 5_000, name
    assert "`direct-s1-lcas.phi=0.01`: LearningError: boom" in (tmp_path / "results.md").read_text()


def test_fig10_counts_large_errors_where_two_joints_are_near_an_end_of_their_range(tmp_path):
    from devlearn.experiments.aggregate import Run, fig10_metrics
    from devlearn.learning.learner import SamplePool

    rng = np.random.default_rng(0)
    outputs = rng.uniform(0.4, 0.6, (60, 4))  # the middle of the range...
    outputs[:10, :2] = 0.2  # ...but ten samples with shoulder and elbow at its low end
    outputs[10:12, :3] = 0.8  # and two with shoulder, elbow and wrist at its high end
    pool = SamplePool([np.zeros(3)] * 60, list(outputs))
    folder = tmp_path / "run"
    (folder / "pools").mkdir(parents=True)
    np.savez(folder / "pools" / "near_body.npz", **pool.state_dict())
    config = {"learner": {"near_body": {"validation_samples": 10, "test_samples": 30}}}
    Y = pool.split(10, 30, 0).Y_test
    two_near = ((np.abs(Y[:, :3] - 0.2) < 1e-12) | (np.abs(Y[:, :3] - 0.8) < 1e-12)).sum(axis=1) >= 2
    errors = np.where(two_near, 0.3, 0.01)  # the large errors sit where two joints are at an end
    report = {"seed": 0, "networks": {"R1": {"per_sample_error": errors.tolist()}}}
    m = fig10_metrics(Run("r", folder, report, config))
    assert two_near.any() and m["fig10_high_error_rate_two_near"] == 1.0 and m["fig10_high_error_rate_else"] == 0.0
    assert m["fig10_rate_gap"] == 1.0 and m["fig10_high_error_with_two_near"] == 1.0
    assert (m["fig10_high_error_samples"], m["fig10_test_samples"]) == (int(two_near.sum()), 30)
    assert fig10_metrics(Run("r", tmp_path / "no-pools", report, config)) == {}


@pytest.mark.parametrize(("late_gap", "close"), [(0.0005, "yes"), (0.02, "no"), (0.005, "undecided")])
def test_fig9_is_tested_over_its_first_2000_epochs_and_for_closeness_after_them(tmp_path, late_gap, close):
    for seed in SEEDS:
        fake_run(tmp_path, f"developmental-s{seed}", "developmental", seed, 0.02, gap=0, tries=20)
        report_path = tmp_path / f"developmental-s{seed}" / "report.json"
        report = json.loads(report_path.read_text())
        # 2,500 epochs: developmental 0.01 below direct for the first 2,000, then the final gap given.
        wiggle = (seed - 2.5) * 0.0004
        direct = [0.05] * 2500
        dev = [0.04 + wiggle] * 2000 + [0.05 + late_gap + wiggle] * 500
        report["comparison"] = {"developmental": dev, "direct": direct, "lifted_at_epoch": 3}
        report_path.write_text(json.dumps(report))
    by_claim = {c["claim"].split(":")[0]: c for c in claims(groups(load_runs(tmp_path)[0]))}
    first = by_claim["Fig. 9 over the first 2,000 epochs"]
    assert first["holds"] == "yes" and first["effect"] == pytest.approx(-0.01, abs=1e-9)
    after = by_claim["Fig. 9 after 2,000 epochs"]
    assert after["holds"] == close and after["test"].startswith("two one-sided") and after["n"] == len(SEEDS)
    assert after["effect"] == pytest.approx(late_gap, abs=1e-9)


def test_the_largest_G_change_is_measured_at_the_epochs_saturation_is_checked(tmp_path):
    fake_run(tmp_path, "developmental-s0", "developmental", 0, 0.02, gap=0, tries=20)
    path = tmp_path / "developmental-s0"
    report = json.loads((path / "report.json").read_text())
    report["stages"][3]["G"] = [0.9, 0.5, 0.3, 0.25, 0.2, 0.1]  # psi 2: checked at epochs 4 and 6
    (path / "report.json").write_text(json.dumps(report))
    config = json.loads((path / "config.json").read_text())
    config["learner"]["lcas"] = {"psi": 2}
    (path / "config.json").write_text(json.dumps(config))
    from devlearn.experiments.aggregate import run_metrics

    # |G(4) - G(2)| = 0.25, |G(6) - G(4)| = 0.15; the other stages change by less.
    assert run_metrics(load_runs(tmp_path)[0][0])["lcas_largest_G_change"] == pytest.approx(0.25)
