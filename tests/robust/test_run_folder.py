"""What a failed start leaves, and where a run may write."""

import json

import pytest

from devlearn.app.cli import main
from devlearn.learning.curriculum import Curriculum
from robot_hal import HalConnectionError

from .corpus import TINY


def _fail_connect(self):
    raise HalConnectionError("sim: the supply is off")


def test_a_start_that_fails_leaves_a_folder_that_resume_accepts(tmp_path, monkeypatch, capsys):
    from backends.sim.robot import SimRobot

    out = tmp_path / "run"
    monkeypatch.setattr(SimRobot, "_connect", _fail_connect)
    assert main(["--profile", str(TINY), "--out", str(out), "--rerun", "off"]) == 1
    assert "the supply is off" in capsys.readouterr().err.strip().splitlines()[-1]
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]
    # A new run into it is refused (it holds a run); --resume starts it from the first stage.
    assert main(["--profile", str(TINY), "--out", str(out), "--rerun", "off"]) == 2
    assert "use --resume" in capsys.readouterr().err
    monkeypatch.undo()
    seen = {}

    def run_instead(self, resume=False, on_evaluation=None):
        seen["resume"] = resume
        raise KeyboardInterrupt

    monkeypatch.setattr(Curriculum, "run", run_instead)
    assert main(["--resume", str(out), "--rerun", "off"]) == 130
    assert seen == {"resume": False}  # no checkpoint yet: from stage 1, in the same folder
    assert json.loads((out / "config.json").read_text())["learner"]["profile"] == "tiny"


@pytest.mark.parametrize("profile_name", ["../../escape", "a/b", ".hidden"])
def test_a_profile_name_cannot_climb_out_of_runs(tmp_path, monkeypatch, capsys, profile_name):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.toml").write_text(f'extends = "{TINY}"\nprofile = "{profile_name}"\n')
    assert main(["--profile", str(tmp_path / "p.toml"), "--rerun", "off"]) == 2
    assert "not a plain name" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


def test_the_default_run_folder_name_is_one_folder_under_runs():
    from devlearn.app.run import safe_name

    assert safe_name("2026-sim-../../x-s0") == "2026-sim-.._.._x-s0"
    assert "/" not in safe_name("a/b") and not safe_name("..").startswith(".")


def test_the_profile_file_a_run_started_with_has_no_difference_from_its_saved_profile(tmp_path):
    """--resume --profile FILE compares FILE with the saved profile: unchanged, nothing differs."""
    from devlearn.app.run import first_difference
    from devlearn.runs.profile import load_profile
    from robot_hal import configfile

    from .corpus import make_run_folder

    make_run_folder(tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["learner"]
    assert first_difference(saved, configfile.to_plain(load_profile(str(TINY)))) is None
    changed = configfile.to_plain(load_profile(str(TINY), {"lcas": {"max_epochs": 61}}))
    assert first_difference(saved, changed) == "lcas.max_epochs: 60 then, 61 now"
