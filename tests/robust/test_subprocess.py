"""A handful of the corpus through the real console entry point, in a process of its own: the one
line is all the user sees (no logging noise, no traceback), whatever Python prints at exit."""

import subprocess
import sys

import pytest

from .corpus import all_cases

SAMPLE = ["profile-file-latin1", "profile-file-nested_tables", "robot-run-rule-max_velocity_1e12",
          "run-seed=-1", "folder-resume-npz-not-a-zip", "out-foreign-R1.npz", "calibration-file-duplicate_joint"]


@pytest.mark.parametrize("name", SAMPLE)
def test_one_line_from_a_real_process(name, tmp_path):
    argv = all_cases()[name](tmp_path)
    proc = subprocess.run([sys.executable, "-m", "devlearn", *argv], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
