import pytest

from devlearn.runs.profile import load_profile
from robot_hal import ConfigError


def test_profiles_load_and_a_network_larger_than_its_pool_is_refused(tmp_path):
    for name in ("quick", "default", "paper"):
        assert load_profile(name).profile == name
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "quick"\n[r2]\ncentres = 500\n')
    with pytest.raises(ConfigError, match=r"r2\.centres: 500 centres need at least as many mobile"):
        load_profile(str(bad))


def test_the_paper_profile_keeps_plain_descent_and_cg_refuses_mini_batches(tmp_path):
    assert load_profile("paper").r1.optimizer == "gd" and load_profile("default").r1.optimizer == "cg"
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "quick"\n[r1]\nbatch_size = 32\n')
    with pytest.raises(ConfigError, match="r1.*full batches"):
        load_profile(str(bad))


def test_the_learners_timings_come_from_the_profile(tmp_path):
    from devlearn.runs.profile import TimingConfig

    for name in ("default", "quick", "paper"):
        cfg = load_profile(name)
        # The values the skills had built in before they moved here: the figures depend on them.
        assert cfg.timing == TimingConfig(arm_move_s=3.0, gripper_move_s=2.0, loosen_move_s=1.0, toy_settle_s=0.2,
                                          trial_settle_s=0.3, placement_tries=20, view_tries=8)
        assert (cfg.vision.scan_tilts, cfg.vision.scan_pans, cfg.saccade.settle_timeout_s) == (4, 5, 2.0)
    mine = tmp_path / "slow.toml"
    mine.write_text('extends = "quick"\n[timing]\narm_move_s = 6.0\n')
    assert load_profile(str(mine)).timing.arm_move_s == 6.0


def test_a_relative_extends_is_found_beside_the_file_not_in_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "parent.toml").write_text('extends = "quick"\nwrist_fixed = 0.25\n')
    (tmp_path / "child.toml").write_text('extends = "base/parent.toml"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_profile(str(tmp_path / "child.toml"))
    assert cfg.wrist_fixed == 0.25 and cfg.hand_eye.train_samples == 60


def test_the_dataclass_defaults_are_the_default_profile():
    """One default, not two: default.toml sets no key, and a profile file that names no parent gets
    the default profile for everything it leaves out."""
    import tomllib

    from devlearn.runs.profile import PROFILES_DIR, LearnerConfig, load_profile

    assert tomllib.loads((PROFILES_DIR / "default.toml").read_text()) == {}
    assert load_profile("default") == LearnerConfig("default")
    for name in ("quick", "paper"):
        text = (PROFILES_DIR / f"{name}.toml").read_text()
        assert 'extends = "default"' in text, f"{name}.toml should say what it changes from default"
