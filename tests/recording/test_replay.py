"""`devlearn replay`: a finished run's learning again from its pools, exactly with its own profile."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from devlearn.app.cli import main
from devlearn.experiments.aggregate import Run

from .helpers import cli

sys.path.insert(0, str(Path(__file__).parents[2]))  # benchmarks/ is a folder of the checkout, not installed
from benchmarks.publish_claims import today  # noqa: E402


def read(folder):
    return json.loads((folder / "report.json").read_text())


def test_a_replay_with_the_runs_own_profile_is_the_run_digit_for_digit(micro_run, tmp_path, capsys):
    out = tmp_path / "own"
    assert main(["replay", str(micro_run["dir"]), "--out", str(out)]) == 0
    run, again = micro_run["report"], read(out)
    assert again["networks"] == run["networks"] and again["comparison"] == run["comparison"]
    for a, b in zip(run["stages"], again["stages"], strict=True):
        assert (b["constraint"], b["G"], b["epochs"], b["saturated"]) == (a["constraint"], a["G"], a["epochs"],
                                                                            a["saturated"])
        assert b.get("train_error") == a.get("train_error") and b.get("test_error") == a.get("test_error")
    assert again["evaluation"] is None and again["replay"] == {"run": str(micro_run["dir"]), "set": {}}
    assert (out / "figures" / "developmental_vs_direct.png").is_file()


def test_other_learner_keys_give_another_complete_report(micro_run, tmp_path):
    out = tmp_path / "gd"
    assert main(["replay", str(micro_run["dir"]), "--out", str(out), "--set", "r1.optimizer=gd",
                 "--set", "r1.lr_scale=lipschitz"]) == 0
    run, gd = micro_run["report"], read(out)
    assert gd["networks"]["R1"]["test_error"] != run["networks"]["R1"]["test_error"]
    assert gd["networks"]["R2"] == run["networks"]["R2"]  # R2 learns from the walks alone
    assert [s["constraint"] for s in gd["stages"]] == [s["constraint"] for s in run["stages"]]
    assert all(s["G"] for s in gd["stages"][2:]) and gd["replay"]["set"] == {"r1.optimizer": "gd",
                                                                            "r1.lr_scale": "lipschitz"}


@pytest.mark.parametrize(("setting", "message"), [
    ("vision.pan_range=[0, 1]", "--set vision.pan_range: changes what the robot collects"),
    ("near_body.train_samples=100000", "a replay learns from at most the run's own"),
    ("r1.centres=abc", "r1.centres: expected an integer"),
    ("r1.nope=1", "unknown profile key 'r1.nope'"),
])
def test_a_key_a_replay_cannot_honour_is_one_line_and_nothing_written(micro_run, tmp_path, capsys, setting, message):
    out = tmp_path / "bad"
    assert main(["replay", str(micro_run["dir"]), "--out", str(out), "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_an_unfinished_run_or_no_run_is_refused(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "none")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_experiment_replay_replays_every_run_of_a_folder_under_a_grid_on_ray(micro_run, tmp_path, capsys):
    source = tmp_path / "source"
    shutil.copytree(micro_run["dir"], source / "m0", ignore=shutil.ignore_patterns("*.rrd"))
    spec = tmp_path / "grid.toml"
    spec.write_text('name = "grid"\n[overrides]\n"r1.optimizer" = ["cg", "gd"]\n"r1.lr_scale" = "lipschitz"\n')
    out = tmp_path / "out"
    argv = cli("experiment", "replay", str(source), str(spec), "--out", str(out), "--workers", "2")
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # The micro profile's own optimiser is cg, which lr_scale does not touch: that replay is the run.
    assert read(out / "runs" / "m0-r1.optimizer=cg")["networks"] == micro_run["report"]["networks"]
    gd = read(out / "runs" / "m0-r1.optimizer=gd")
    assert not (out / "runs" / "m0-r1.optimizer=gd" / "figures").exists()  # the report draws the study's
    assert gd["networks"]["R1"]["test_error"] != micro_run["report"]["networks"]["R1"]["test_error"]
    again = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "all 2 runs finished" in again.stderr
    assert main(["experiment", "report", str(out)]) == 0
    result = json.loads((out / "results.json").read_text())
    assert [g["overrides"]["r1.optimizer"] for g in result["groups"]] == ["cg", "gd"]
    # Nor is a run's replay one of its experiment's runs: the source folder still holds one run.
    assert main(["replay", str(source / "m0")]) == 0 and main(["experiment", "report", str(source)]) == 0
    assert len(json.loads((source / "results.json").read_text())["groups"]) == 1


def test_a_replay_grid_that_changes_what_the_robot_collects_is_refused(micro_run, tmp_path, capsys):
    source = tmp_path / "source"
    shutil.copytree(micro_run["dir"], source / "m0", ignore=shutil.ignore_patterns("*.rrd"))
    spec = tmp_path / "grid.toml"
    spec.write_text('[overrides]\n"vision.pan_range" = [[0.0, 1.0], [0.1, 0.9]]\n')
    assert main(["experiment", "replay", str(source), str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "overrides.vision.pan_range: changes what the robot collects" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_replay_spec_replays_only_the_curricula_it_names(micro_run, tmp_path):
    from devlearn.experiments.aggregate import load_runs
    from devlearn.experiments.spec import load_replay_spec
    from robot_hal import ConfigError

    sources, _, _ = load_runs(micro_run["dir"].parent)  # the micro run is developmental
    spec = tmp_path / "direct-only.toml"
    spec.write_text('name = "d"\ncurricula = ["direct"]\n[overrides]\n"lcas.phi" = [0.01, 0.02]\n')
    with pytest.raises(ConfigError, match="curricula: the source folder has no finished direct run"):
        load_replay_spec(spec, sources)
    spec.write_text(spec.read_text().replace('["direct"]', '["developmental", "direct"]'))
    assert len(load_replay_spec(spec, sources)[0].runs) == 2 * len(sources)
    spec.write_text(spec.read_text().replace('["developmental", "direct"]', '["sideways"]'))
    with pytest.raises(ConfigError, match="curricula: expected developmental or direct"):
        load_replay_spec(spec, sources)


def test_the_shipped_replay_studies_load_against_a_finished_run(micro_run):
    from devlearn.experiments.aggregate import load_runs
    from devlearn.experiments.spec import load_replay_spec
    from robot_hal import ConfigError

    sources, _, _ = load_runs(micro_run["dir"].parent)
    spec, folders = load_replay_spec("replay-lcas", sources)
    assert len(spec.runs) == 27 * len(sources) and set(folders.values()) == {micro_run["dir"]}
    assert len(load_replay_spec("replay-fig9-long", sources)[0].runs) == len(sources)
    # The micro run collected 12 near-body training samples: the sample study cannot cut it to 50.
    from devlearn.errors import UsageError

    with pytest.raises(UsageError, match="near_body.train_samples=50: a replay learns from at most the run's own 12"):
        load_replay_spec("sample-efficiency", sources)
    # A grid point the run cannot learn under is refused before anything runs, naming the key.
    with pytest.raises(ConfigError, match="r1.centres: 40 centres need at least as many hand_eye training"):
        load_replay_spec("replay-development", sources)


def test_the_claims_page_says_whether_this_commit_learns_the_kept_runs_bits(micro_run, tmp_path):
    kept = Run("developmental-s0", micro_run["dir"], micro_run["report"], {})
    assert "`developmental-s0` learns the kept bits; so the runs describe this commit's learner." in today(
        [kept], tmp_path)
    other = json.loads(json.dumps(micro_run["report"]))
    other["stages"][3]["epochs"] += 1  # as if an older learner had stopped the stage an epoch later
    text = today([Run("developmental-s0", micro_run["dir"], other, {})], tmp_path)
    assert "`developmental-s0` differs (stages[1].epochs:" in text and "not this one" in text
