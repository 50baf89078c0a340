"""The paper-claims page's studies: every table cell and the sentence that names the deciding factor
are computed from the runs (benchmarks/publish_claims.py), on runs whose answer the test chose."""

import json
import sys
from pathlib import Path

from devlearn.experiments.aggregate import load_runs

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[2]))  # benchmarks/ is a folder of the checkout, not installed
from exp_helpers import fake_run  # noqa: E402

from benchmarks.publish_claims import (  # noqa: E402
    development_section,
    fig10_section,
    finished_replay,
    lcas_section,
    samples_section,
)

SEEDS = range(5)


def grid(root: Path, points: list[dict], error) -> list:
    """Fake runs of both curricula at every grid point, each with the error ``error(point, curriculum,
    seed)``, as an experiment folder that records each run's overrides."""
    jobs = []
    for point in points:
        for curriculum in ("developmental", "direct"):
            for seed in SEEDS:
                run_id = "-".join([curriculum, f"s{seed}", *(f"{k}={v}" for k, v in point.items())])
                fake_run(root / "runs", run_id, curriculum, seed, error(point, curriculum, seed), gap=0, tries=20)
                jobs.append({"id": run_id, "overrides": point})
    (root / "experiment.json").write_text(json.dumps({"name": "g", "runs": jobs, "swept": {}}))
    return load_runs(root)[0]


def test_the_development_study_names_the_factor_that_moves_the_error(tmp_path):
    points = [{"r1.optimizer": o, "r1.centres": c} for o in ("cg", "gd") for c in (6, 40)]
    # gd costs 0.02 whatever the centres and the curriculum; the centres cost 0.001, within the noise.
    runs = grid(tmp_path, points, lambda p, cur, s: 0.01 + 0.02 * (p["r1.optimizer"] == "gd")
                + 0.001 * (p["r1.centres"] == 6) + 0.002 * (s % 3))
    text = "\n".join(development_section(runs))
    assert "**optimiser decides R1's error**: cg - gd moves it by -0.0200" in text
    assert "| gd | 40 | 0.0316 ± 0.0017 [5] | 0.0316 ± 0.0017 [5] |" in text
    assert "| R1 centres | 6 - 40 | +0.001 [" in text  # levels in their natural order
    assert text.count("**undecided**") == 4  # the curricula do not differ at any point


def test_no_factor_is_named_when_none_is_significant(tmp_path):
    points = [{"r1.optimizer": o, "r1.centres": 40} for o in ("cg", "gd")]
    runs = grid(tmp_path, points, lambda p, cur, s: 0.02 + 0.002 * (s % 3))
    assert "No factor changes R1's error significantly at 0.05" in "\n".join(development_section(runs))


def test_fig10_at_the_study_points_is_decided_after_holm_over_the_points_tested():
    def claim(setting, effect, p):
        return {"claim": "Fig. 10: large errors near the ends", "paper": "near the extremum", "setting": setting,
                "ours": f"{effect:.4f}", "effect": effect, "ci95": [effect - 0.01, effect + 0.01] if p else None,
                "p_value": p, "test": "one-sample t-test (two-sided)", "holds": "yes" if p else "undecided"}

    # Tested: 0.01, 0.02, 0.04 -> Holm 0.03, 0.04, 0.04 (yes, yes, yes); the fourth could not be tested.
    text = "\n".join(fig10_section([claim("a", 0.09, 0.01), claim("b", 0.05, 0.04), claim("c", 0.07, 0.02),
                                    claim("d", 0.0, None), {"claim": "Fig. 5: other"}]))
    assert "over the 3 points where a test could be made" in text and "holds at **3 of 4** points" in text
    row_b = "| b | 0.0500 | +0.05 [+0.04, +0.06] | 0.04 (one-sample t-test (two-sided)) | **yes** | 0.04 | **yes** |"
    assert row_b in text
    # Alone each is below 0.05; over the family of two, 0.04 and 0.03 become 0.06: undecided.
    text = "\n".join(fig10_section([claim("a", 0.09, 0.04), claim("b", 0.05, 0.03)]))
    assert "holds at **0 of 2** points" in text and text.count("| **yes** | 0.06 | **undecided** |") == 2
    assert fig10_section([claim("x", 0.0, None)])[0].endswith("(against it at 0).") and not fig10_section([])


def test_the_sample_study_tabulates_error_and_tries_per_training_size(tmp_path):
    runs = grid(tmp_path, [{"near_body.train_samples": n} for n in (50, 400)],
                lambda p, cur, s: (0.05 if p["near_body.train_samples"] == 50 else 0.02)
                + (0.01 if cur == "direct" else 0) + 0.001 * s)
    for r in runs:  # a replay's config.json holds its own training size
        r.config["learner"]["near_body"]["train_samples"] = r.overrides["near_body.train_samples"]
    lines = "\n".join(samples_section(runs, None)).splitlines()
    rows = [line for line in lines if line.startswith(("| 50 ", "| 400 "))]
    assert rows[0].startswith("| 50 | 0.0520 ± 0.0016 [5] | 40 ± 0 [5] | 0.0620 ± 0.0016 [5] |")
    assert rows[1].startswith("| 400 |") and rows[1].endswith("**yes** |")  # developmental 0.01 below


def test_the_lcas_study_says_whether_eps_can_bind(tmp_path):
    runs = grid(tmp_path, [{"lcas.psi": 10, "lcas.eps": e, "lcas.phi": 0.02} for e in (0.5, 0.005)],
                lambda p, cur, s: 0.02 + 0.001 * s)
    text = "\n".join(lcas_section(runs, runs))
    # fake_run's curves have two epochs: no epoch where Sat is checked at psi = 10.
    assert "No run has the curves to measure G's changes." in text
    assert "| 10 | 0.5 | 0.02 |" in text and "| 10 | 0.005 | 0.02 |" in text


def test_a_finished_replay_is_read_as_it_is_and_any_other_is_replayed(tmp_path):
    source, out = tmp_path / "campaign", tmp_path / "replay-lcas"
    source.mkdir()
    ids = ["developmental-s0-lcas.psi=5", "developmental-s1-lcas.psi=5"]
    (out / "runs").mkdir(parents=True)
    (out / "experiment.json").write_text(json.dumps({
        "name": "replay-lcas", "replay_of": str(source), "code": {"commit": "abc"},
        "runs": [{"id": i, "overrides": {"lcas.psi": 5}} for i in ids]}))
    (out / "runs" / ids[0]).mkdir()
    (out / "runs" / ids[0] / "report.json").write_text("{}")
    assert not finished_replay(source, "replay-lcas", out)  # one run still to replay
    (out / "runs" / ids[1]).mkdir()
    (out / "runs" / ids[1] / "report.json").write_text("{}")
    assert finished_replay(source, "replay-lcas", out)
    assert not finished_replay(tmp_path / "other", "replay-lcas", out)  # replayed from another campaign
    assert not finished_replay(source, "sample-efficiency", out)  # another study
    assert not finished_replay(source, "replay-lcas", tmp_path / "nothing-yet")


def test_a_campaign_still_running_gets_its_claims_but_no_studies(tmp_path, monkeypatch):
    import benchmarks.publish_claims as publish_claims

    campaign = tmp_path / "campaign"
    grid(campaign, [{}], lambda p, cur, s: 0.02 + 0.001 * s)
    meta = json.loads((campaign / "experiment.json").read_text())
    meta["runs"].append({"id": "direct-s9", "overrides": {}})  # not finished yet
    (campaign / "experiment.json").write_text(json.dumps(meta))

    def no_replay(*args):
        raise AssertionError("a study was replayed over an unfinished campaign")

    monkeypatch.setattr(publish_claims, "replay_study", no_replay)
    monkeypatch.setattr(publish_claims, "SECTIONS", tmp_path / "results")
    # Fake runs have no pools to replay; tests/recording/test_replay.py checks today() on a real one.
    monkeypatch.setattr(publish_claims, "today", lambda runs, out: "replayed today")
    rows, lines = publish_claims.profile_section(campaign, tmp_path / "work", 1)
    text = "\n".join(lines)
    assert "10 of 11 runs finished (5 developmental, 5 direct)" in text
    assert "Its studies are replayed once all 11 runs are finished" in text
    assert any(r[0].startswith("Fig. 4 after the release") and r[2] for r in rows)
    assert (tmp_path / "results" / "paper-claims" / "p" / "fig9.png").stat().st_size > 5_000


def test_every_study_loads_against_both_kept_campaigns():
    """The studies publish_claims replays are valid at every grid point for both profiles' runs (the
    paper profile's mini-batch gd refused cg until the development study fixed full batches)."""
    from benchmarks.publish_claims import STUDIES
    from devlearn.experiments.spec import load_replay_spec

    for profile in ("default", "paper"):
        sources = load_runs(Path(__file__).parents[2] / "docs" / "results" / "campaign" / profile)[0]
        assert len(sources) == 20
        for study in STUDIES:
            spec, _ = load_replay_spec(study, sources)
            assert spec.runs
