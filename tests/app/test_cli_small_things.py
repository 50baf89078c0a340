"""The small things of a CLI: --set KEY=VALUE validated like a profile and recorded, --version, and
the closest match for a mistyped option, command or profile key."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from devlearn.app.cli import main
from devlearn.runs.profile import apply_settings, load_profile, parse_setting, profile_keys

TINY = str(Path(__file__).parents[1] / "e2e" / "tiny.toml")


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_a_setting_is_a_toml_value_or_a_plain_string():
    assert parse_setting("lcas.phi=0.03") == ("lcas.phi", 0.03)
    assert parse_setting("r1.optimizer=gd") == ("r1.optimizer", "gd")
    assert parse_setting("hand_eye.ranges.elbow=[-0.5, 0.1]") == ("hand_eye.ranges.elbow", [-0.5, 0.1])
    cfg, dotted = apply_settings(load_profile("quick"), ["lcas.phi=0.03", "lcas.phi=0.04", "tracking.enabled=true"])
    assert cfg.lcas.phi == 0.04 and cfg.tracking.enabled and dotted == {"lcas.phi": 0.04, "tracking.enabled": True}
    assert cfg.hand_eye == load_profile("quick").hand_eye  # a table keeps what the settings leave out
    assert "lcas.phi" in profile_keys() and "r2.centres" in profile_keys() and "profile" not in profile_keys()


@pytest.mark.parametrize(("argv", "needle"), [
    (["--set", "lcas.phii=0.03"], "unknown profile key 'lcas.phii' (did you mean lcas.phi"),
    (["--set", "lcas.phi=abc"], "lcas.phi: expected a number"),
    (["--set", "lcas.phi=-1"], "lcas.phi"),
    (["--set", "lcas=3"], "names a whole table"),
    (["--set", "phi"], "expected KEY=VALUE"),
    (["--profle", "quick"], "did you mean --profile?"),
    (["evalute", "--run", "x"], "unknown command 'evalute' (did you mean evaluate?)"),
    (["evaluate", "--run", "x", "--trails", "3"], "did you mean --trials?"),
])
def test_mistakes_get_one_line_with_the_closest_match(argv, needle, capsys):
    assert exit_code(["--profile", "quick", *argv] if argv[0] == "--set" else argv) == 2
    assert needle in one_line_error(capsys)


def exit_code(argv: list[str]) -> int:
    """What ``devlearn ARGV`` exits with: main's return value, or argparse's exit."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_version_names_the_version(capsys):
    assert exit_code(["--version"]) == 0
    assert capsys.readouterr().out.startswith("devlearn 0.")


def test_a_run_records_its_settings_and_resume_refuses_new_ones(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", TINY,
                             "--set", "lcas.phi=0.03", "--out", str(out), "--rerun", "off"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "config.json").exists():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    saved = json.loads((out / "config.json").read_text())
    assert saved["set"] == {"lcas.phi": 0.03} and saved["learner"]["lcas"]["phi"] == 0.03
    done = subprocess.run([sys.executable, "-m", "devlearn", "--resume", str(out), "--set", "lcas.phi=0.05"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--set cannot change a run" in done.stderr
