"""A network that diverges stops the run with one line (exit 1), its checkpoints kept."""

import json

from devlearn.app.cli import main

from .corpus import TINY


def test_a_diverging_network_is_one_line_and_the_earlier_stages_stay_checkpointed(tmp_path, capsys):
    profile = tmp_path / "hot.toml"
    profile.write_text(f'extends = "{TINY}"\n[r1]\noptimizer = "gd"\nlearning_rate = 1e8\nlr_scale = "none"\n')
    out = tmp_path / "run"
    assert main(["--profile", str(profile), "--out", str(out), "--rerun", "off"]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("devlearn: learning stopped: RBF training diverged"), last
    assert json.loads((out / "checkpoint.json").read_text())["stage"] == 1  # fixation and saccade kept
