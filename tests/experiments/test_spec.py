"""Experiment specs: every bad spec gets one line naming the key; the grid is the product."""

import json
import time
from pathlib import Path

import pytest
from devlearn_experiments import shipped

from devlearn.experiments.spec import load_spec
from devlearn.experiments.task import profile_toml
from devlearn.runs.profile import load_profile
from robot_hal import ConfigError, configfile

GOOD = 'profile = "quick"\nseeds = [0, 1]\ncurricula = ["developmental", "direct"]\n'

# (spec text, the key the error must name, a phrase of the message)
BAD = [
    ('seeds = [0]\ncurricula = ["direct"]\n', "profile", "missing required key"),
    ('profile = "quick"\ncurricula = ["direct"]\n', "seeds", "missing required key"),
    ('profile = "quick"\nseeds = [0]\n', "curricula", "missing required key"),
    (GOOD + "colour = 3\n", "colour", "unknown key"),
    ('profile = "nope"\nseeds = [0]\ncurricula = ["direct"]\n', "unknown profile 'nope'", "profiles:"),
    ('profile = 3\nseeds = [0]\ncurricula = ["direct"]\n', "profile", "expected a profile name"),
    ('profile = "quick"\nseeds = []\ncurricula = ["direct"]\n', "seeds", "non-empty list"),
    ('profile = "quick"\nseeds = [0, "1"]\ncurricula = ["direct"]\n', "seeds", "expected integers"),
    ('profile = "quick"\nseeds = [-1]\ncurricula = ["direct"]\n', "seeds", "expected integers >= 0"),
    ('profile = "quick"\nseeds = [2, 2]\ncurricula = ["direct"]\n', "seeds", "listed twice"),
    ('profile = "quick"\nseeds = {start = 0}\ncurricula = ["direct"]\n', "seeds", "{start = S, count = N}"),
    ('profile = "quick"\nseeds = {start = 0, count = 0}\ncurricula = ["direct"]\n', "seeds", "count >= 1"),
    ('profile = "quick"\nseeds = [0]\ncurricula = ["sideways"]\n', "curricula", "developmental or direct"),
    ('profile = "quick"\nseeds = [0]\ncurricula = []\n', "curricula", "non-empty list"),
    (GOOD + 'backend = "warp"\n', "backend", "expected one of"),
    (GOOD + 'record = "yes"\n', "record", "true or false"),
    (GOOD + "robots = 0\n", "robots", "1..64"),
    (GOOD + "robots = true\n", "robots", "1..64"),
    (GOOD + 'backend = "serial"\nrobots = 2\n', "robots", "a physical fleet is out of scope"),
    (GOOD + '[overrides]\n"lcas.phy" = 0.1\n', "overrides.lcas.phy", "unknown profile key 'lcas.phy'"),
    (GOOD + '[overrides]\n"lcaz.phi" = 0.1\n', "overrides.lcaz.phi", "unknown profile key 'lcaz'"),
    (GOOD + '[overrides]\n"lcas" = 0.1\n', "overrides.lcas", "names a whole table"),
    (GOOD + '[overrides]\n"lcas.phi.x" = 0.1\n', "overrides.lcas.phi.x", "no keys below it"),
    (GOOD + '[overrides]\nlcas.phi = 0.1\n', "overrides.lcas", "quote dotted keys"),
    (GOOD + '[overrides]\n"lcas.phi" = []\n', "overrides.lcas.phi", "sweeps nothing"),
    (GOOD + '[overrides]\n"lcas.phi" = [0.1, 0.1]\n', "overrides.lcas.phi", "listed twice"),
    (GOOD + '[overrides]\n"lcas.phi" = "low"\n', "lcas.phi", "expected a number"),
    (GOOD + '[overrides]\n"lcas.phi" = [0.02, -1.0]\n', "lcas.phi", "expected a value > 0"),
    (GOOD + '[overrides]\n"rbf.optimizer" = "sgd"\n', "overrides.rbf.optimizer", "unknown profile key 'rbf'"),
    (GOOD + '[overrides]\n"r1.optimizer" = "sgd"\n', "r1.optimizer", "expected one of"),
    (GOOD + '[overrides]\n"near_body.train_samples" = [10, 100]\n', "near_body.train_samples = 10", "r1.centres"),
    ("profile = \n", "not valid TOML", ""),
    ('profile = "quick"\nseeds = {start = 0, count = 100000000}\ncurricula = ["direct"]\n', "seeds",
     "more than 10000 runs"),
    ('profile = "quick"\nseeds = {start = 4294967295, count = 2}\ncurricula = ["direct"]\n', "seeds",
     "below 4294967296"),
    ('profile = "quick"\nseeds = [4294967296]\ncurricula = ["direct"]\n', "seeds", "< 4294967296"),
    ('profile = "quick"\nseeds = {start = 0, count = 5001}\ncurricula = ["direct", "developmental"]\n', "seeds",
     "10002 runs"),
    (GOOD + 'name = "../../../x"\n', "name", "letters, digits"),
    (GOOD + 'name = "/tmp/x"\n', "name", "letters, digits"),
    (GOOD + 'name = ".."\n', "name", "letters, digits"),
    (GOOD + 'name = ""\n', "name", "letters, digits"),
]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("text", "key", "phrase"), BAD, ids=[f"{k}|{p}" for _, k, p in BAD])
def test_a_bad_spec_is_one_line_naming_the_key(tmp_path, text, key, phrase):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_spec(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and key in msg and phrase in msg, msg


def test_a_grid_beyond_10000_runs_is_refused_before_it_is_built(tmp_path):
    keys = ["lcas.phi", "lcas.psi", "lcas.eps", "r1.width", "r1.learning_rate", "saccade.babble_std"]
    sweeps = "".join(f'"{k}" = [{", ".join(str(0.01 * (i + 1)) for i in range(10))}]\n' for k in keys)
    path = write(tmp_path, GOOD + "[overrides]\n" + sweeps)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="the grid has 4000000 runs"):
        load_spec(path)
    assert time.perf_counter() - t0 < 0.5


def test_the_grid_is_seeds_times_curricula_times_every_swept_value(tmp_path):
    spec = load_spec(write(tmp_path, 'profile = "quick"\nseeds = {start = 3, count = 2}\n'
                                     'curricula = ["developmental", "direct"]\n[overrides]\n'
                                     '"lcas.phi" = [0.01, 0.02, 0.04]\n"r1.optimizer" = ["gd", "cg"]\n'
                                     '"near_body.test_samples" = 30\n'))
    assert spec.seeds == (3, 4)
    assert len(spec.runs) == 2 * 2 * 3 * 2 == len({r.id for r in spec.runs})
    cells = {(r.seed, r.curriculum, r.overrides["lcas.phi"], r.overrides["r1.optimizer"]) for r in spec.runs}
    assert len(cells) == 24
    for r in spec.runs:
        assert r.learner["lcas"]["phi"] == r.overrides["lcas.phi"] and r.learner["r1"]["optimizer"] == r.overrides[
            "r1.optimizer"]
        assert r.learner["near_body"]["test_samples"] == 30 and r.overrides["near_body.test_samples"] == 30
        assert r.learner["profile"] == "quick" and r.learner["lcas"]["psi"] == 10
    assert spec.runs[0].id == "developmental-s3-lcas.phi=0.01-r1.optimizer=gd"


def test_robots_run_each_run_on_a_fleet_and_one_robot_keeps_the_fingerprint(tmp_path):
    from devlearn.experiments.task import devlearn_argv

    one, fleet = (load_spec(write(tmp_path, GOOD + extra)) for extra in ("", "robots = 2\n"))
    assert "robots" not in one.runs[0].as_dict() and load_spec(write(tmp_path, GOOD + "robots = 1\n")).fingerprint \
        == one.fingerprint
    assert all(r.robots == 2 for r in fleet.runs) and fleet.fingerprint != one.fingerprint
    argv = devlearn_argv(fleet.runs[0].as_dict(), tmp_path / "run", tmp_path / "p.toml", resume=False)
    assert argv[argv.index("--robots") + 1] == "2"
    assert "--robots" not in devlearn_argv(one.runs[0].as_dict(), tmp_path / "run", tmp_path / "p.toml", resume=False)


def test_a_list_valued_key_takes_a_list_as_one_value_and_a_list_of_lists_as_a_sweep(tmp_path):
    one = load_spec(write(tmp_path, GOOD + '[overrides]\n"mobile.step_forward" = [1.0, 3.0]\n'))
    assert len(one.runs) == 4 and one.swept == {} and one.runs[0].learner["mobile"]["step_forward"] == [1.0, 3.0]
    sweep = load_spec(write(tmp_path, GOOD + '[overrides]\n"near_body.ranges.wrist" = [[0.3, 1.9], [0.5, 1.5]]\n'))
    assert len(sweep.runs) == 8 and {tuple(r.learner["near_body"]["ranges"]["wrist"]) for r in sweep.runs} == {
        (0.3, 1.9), (0.5, 1.5)}


def test_no_override_runs_the_profile_unchanged_and_the_fingerprint_follows_the_grid(tmp_path):
    spec = load_spec(write(tmp_path, GOOD))
    assert all(r.learner == configfile.to_plain(load_profile("quick")) for r in spec.runs)
    again = load_spec(write(tmp_path, "# a comment changes nothing\n" + GOOD))
    assert again.fingerprint == spec.fingerprint
    assert load_spec(write(tmp_path, GOOD.replace("[0, 1]", "[0, 2]"))).fingerprint != spec.fingerprint


def test_a_profile_path_is_relative_to_the_spec(tmp_path):
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "mine.toml").write_text('extends = "quick"\n[lcas]\nphi = 0.03\n')
    spec = load_spec(write(tmp_path, GOOD.replace('"quick"', '"p/mine.toml"')))
    assert spec.profile == "mine" and spec.runs[0].learner["lcas"]["phi"] == 0.03


@pytest.mark.parametrize("name", ["quick-smoke", "default-5", "campaign-default", "campaign-paper", "paper",
                                  "paper-4", "lcas-sweep"])
def test_every_shipped_spec_loads_by_name_and_by_path(name):
    by_name, by_path = load_spec(name), load_spec(str(shipped(f"{name}.toml")))
    assert by_name.fingerprint == by_path.fingerprint and len(by_name.runs) >= 4
    assert {r.curriculum for r in by_name.runs} == {"developmental", "direct"}


def test_shipped_spec_sizes():
    assert len(load_spec("quick-smoke").runs) == 4 and len(load_spec("paper").runs) == 100
    assert len(load_spec("paper-4").runs) == 8
    assert len(load_spec("campaign-default").runs) == len(load_spec("campaign-paper").runs) == 20


@pytest.mark.parametrize("profile", ["quick", "default", "paper"])
def test_the_profile_a_node_receives_loads_back_into_the_same_config(tmp_path, profile):
    plain = configfile.to_plain(load_profile(profile))
    path = tmp_path / f"{profile}.toml"
    path.write_text(profile_toml(plain))
    assert configfile.to_plain(load_profile(str(path))) == plain
    assert json.dumps(plain, sort_keys=True) == json.dumps(configfile.to_plain(load_profile(str(path))), sort_keys=True)
