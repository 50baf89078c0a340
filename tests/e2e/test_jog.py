"""``devlearn jog``: a scripted key stream moves a joint through the HAL, is clamped at its limit, and
torque is off after q, after the end of the keys and after an exception."""

from __future__ import annotations

import io
import json
import re

import pytest

from backends.emulated import DEFAULT_CONFIG
from devlearn.app.cli import main

# Shoulder (key 3), the largest step (0.5 rad), up four times: past its +0.8 rad limit.
TO_THE_LIMIT = "3]]]]++++"


def emulated_config(tmp_path):
    """config/emulated.toml without the twin, writing every servo's last state when the emulator stops."""
    text = DEFAULT_CONFIG.read_text().replace('world = "twin"', 'world = "none"')
    text = text.replace("[emulator]\n", '[emulator]\nfinal_state = "final.json"\n', 1)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path, tmp_path / "final.json"


def shoulder_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("shoulder")]


def reading(line: str) -> float:
    return float(re.match(r"shoulder +([-+][\d.]+) rad", line).group(1))


def test_jog_on_sim_moves_a_joint_and_is_clamped_at_its_limit(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO(TO_THE_LIMIT + "z9+q"))
    assert main(["jog", "--backend", "sim"]) == 0
    out = capsys.readouterr().out
    moves = shoulder_lines(out)[1:]  # after the one the choice printed
    assert reading(moves[0]) == pytest.approx(0.5, abs=0.02) and "CLAMPED" not in moves[0]
    assert "CLAMPED (limit): asked +0.99" in moves[1] and "sent +0.800" in moves[1]
    assert reading(moves[-2]) == pytest.approx(0.8, abs=0.01)
    assert reading(moves[-1]) == pytest.approx(0.0, abs=0.02)  # z: the calibrated zero
    wheels = [line for line in out.splitlines() if line.startswith("wheels")]
    assert float(re.search(r"m1 ([-+][\d.]+)", wheels[-1]).group(1)) == pytest.approx(0.5, abs=0.05)
    assert out.rstrip().endswith("torque off; bye")


def test_a_terminal_gives_keys_without_enter_and_is_restored():
    import os
    import pty
    import termios

    from devlearn.app.jog import keys_from

    master, slave = pty.openpty()
    with os.fdopen(slave, "r") as stream:
        before = termios.tcgetattr(slave)
        with keys_from(stream) as keys:
            assert not termios.tcgetattr(slave)[3] & termios.ICANON  # no line buffering: no Enter needed
            os.write(master, b"3+")
            assert (next(keys), next(keys)) == ("3", "+")
        assert termios.tcgetattr(slave) == before
    os.close(master)


def all_limp(final: dict) -> bool:
    return all(state["torque_enable"] == 0 for state in final.values())


@pytest.mark.parametrize("ending", ["q", ""])  # q, or the end of the input
def test_jog_on_emulated_is_clamped_and_leaves_torque_off(tmp_path, monkeypatch, capsys, ending):
    path, final = emulated_config(tmp_path)
    monkeypatch.setattr("sys.stdin", io.StringIO(TO_THE_LIMIT + ending))
    assert main(["jog", "--backend", "emulated", "--config", str(path)]) == 0
    moves = shoulder_lines(capsys.readouterr().out)[1:]
    assert any("CLAMPED (limit)" in line and "sent +0.800" in line for line in moves)
    assert reading(moves[-1]) == pytest.approx(0.8, abs=0.01)
    state = json.loads(final.read_text())
    assert all_limp(state) and len(state) == 8


class Failing(io.StringIO):
    """A key stream that breaks after its keys (a terminal that went away)."""

    def read(self, size=-1):
        key = super().read(size)
        if not key:
            raise OSError("the terminal went away")
        return key


def test_torque_is_off_after_an_exception(tmp_path, monkeypatch):
    path, final = emulated_config(tmp_path)
    monkeypatch.setattr("sys.stdin", Failing("3]]+"))
    with pytest.raises(OSError, match="went away"):
        main(["jog", "--backend", "emulated", "--config", str(path)])
    state = json.loads(final.read_text())
    shoulder = state["1"]
    assert shoulder["goal_position"] != 2048  # it had moved, under torque
    assert all_limp(state)


def test_jog_help_lists_the_keys(capsys):
    with pytest.raises(SystemExit) as done:
        main(["jog", "--help"])
    assert done.value.code == 0
    assert "z to the calibrated zero" in capsys.readouterr().out
