"""`devlearn check --backend emulated --gui` shows the twin's PyBullet world: without a display it
says so in one line (exit 1) instead of dropping --gui and checking without a window."""

import sys

from devlearn.app.cli import main


def test_gui_reaches_the_twin(monkeypatch, capsys):
    if sys.platform in ("darwin", "win32"):
        return  # PyBullet opens a window there without DISPLAY
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["check", "--backend", "emulated", "--gui"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gui=True needs a display" in err[0], err
