"""Every input of the generated corpus: a non-zero exit, one line on stderr, no traceback, and no
file under the case's folder changed, added or removed. In-process, so the corpus takes seconds."""

import hashlib
from pathlib import Path

import pytest

from devlearn.app.cli import main

from .corpus import CALIBRATION, all_cases, calibration_cases

CASES = all_cases()
# The line of a calibration file's case names the file and the key.
MUST_NAME = {name: (CALIBRATION, key) for name, (_, key) in calibration_cases().items()}


def snapshot(folder: Path) -> dict[str, tuple[str, int]]:
    return {str(p.relative_to(folder)): (hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir",
                                         p.stat().st_mode) for p in sorted(folder.rglob("*"))}


def test_the_corpus_is_large():
    assert len(CASES) >= 200, len(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_and_nothing_is_lost(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default runs/ folder would appear here
    argv = CASES[name](tmp_path)
    before = snapshot(tmp_path)
    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's usage errors
        rc = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc not in (0, None), f"accepted: {argv}"
    assert "Traceback" not in err and len(lines) == 1, err
    for word in MUST_NAME.get(name, ()):
        assert word in lines[0], (word, lines[0])
    assert snapshot(tmp_path) == before, "the command changed files"
