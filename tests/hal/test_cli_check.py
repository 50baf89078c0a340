import subprocess
import sys

from devlearn.app.cli import main


def test_check_memory_lists_eight_joints(capsys):
    assert main(["check", "--backend", "memory"]) == 0
    out = capsys.readouterr().out
    for joint in ("pan", "tilt", "shoulder", "elbow", "wrist", "gripper", "m1", "m2"):
        assert joint in out
    assert "11/11 checks passed" in out


def test_broken_config_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('backend = "sim"\n[robot]\nname = 5\n')
    proc = subprocess.run([sys.executable, "-m", "devlearn", "check", "--backend", "memory", "--config", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "robot.name" in lines[0], proc.stderr


def test_unknown_backend_exits_2_with_one_line():
    proc = subprocess.run([sys.executable, "-m", "devlearn", "check", "--backend", "moon"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "moon" in proc.stderr
