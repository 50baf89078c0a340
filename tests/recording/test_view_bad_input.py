"""`devlearn view` on what is not a recording: one line naming it, exit 2, and no viewer started."""

import os
import subprocess
from pathlib import Path

import pytest

from devlearn.app.cli import main

RRD_HEADER = b"RRF2\x00\x29\x00\x00"  # what rerun-sdk 0.41 writes first


def _loop(tmp: Path) -> Path:
    os.symlink(tmp / "b.rrd", tmp / "a.rrd")
    os.symlink(tmp / "a.rrd", tmp / "b.rrd")
    return tmp / "a.rrd"


def _dangling_in_run(tmp: Path) -> Path:
    (tmp / "run").mkdir()
    os.symlink(tmp / "gone.rrd", tmp / "run" / "recording.rrd")
    return tmp / "run"


def _bytes(data: bytes):
    def make(tmp: Path) -> Path:
        (tmp / "x.rrd").write_bytes(data)
        return tmp / "x.rrd"
    return make


def _folder(tmp: Path) -> Path:
    (tmp / "x.rrd").mkdir()
    return tmp / "x.rrd"


CASES = {  # name -> (make, what the line says)
    "symlink-loop": (_loop, "cannot read it"),
    "dangling-recording": (_dangling_in_run, "a link to nothing"),
    "random-bytes": (_bytes(bytes(range(7, 200))), "not a Rerun recording"),
    "empty": (_bytes(b""), "it is empty"),
    "folder-named-rrd": (_folder, "is a folder"),
}


@pytest.mark.parametrize("web", [False, True], ids=["print", "web"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_not_a_recording_is_one_line_and_no_viewer(name, web, tmp_path, capsys, monkeypatch):
    def no_viewer(*a, **k):
        raise AssertionError("a viewer was started")
    monkeypatch.setattr(subprocess, "call", no_viewer)
    make, says = CASES[name]
    path = make(tmp_path)
    assert main(["view", str(path), "--web" if web else "--print"]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and says in lines[0] and str(path) in lines[0], err


def test_a_file_with_rerun_s_header_is_accepted(tmp_path, capsys):
    (tmp_path / "x.rrd").write_bytes(RRD_HEADER)
    assert main(["view", str(tmp_path / "x.rrd"), "--print"]) == 0
    assert str((tmp_path / "x.rrd").resolve()) in capsys.readouterr().out
