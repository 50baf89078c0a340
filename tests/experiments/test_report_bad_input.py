"""`devlearn experiment report` on folders it did not write or that were cut short: one line, exit 2,
nothing changed; it overwrites only the results files it wrote itself."""

import hashlib
import json
import sys
from pathlib import Path

import pytest

from devlearn.app.cli import main

sys.path.insert(0, str(Path(__file__).parent))
from exp_helpers import fake_run  # noqa: E402

RUN = "developmental-s0"


def experiment(root: Path) -> Path:
    """An experiment folder of one finished run, with experiment.json and attempts.json."""
    fake_run(root / "runs", RUN, "developmental", 0, 0.02, gap=0.001, tries=5)
    (root / "experiment.json").write_text(json.dumps({"name": "e", "runs": [{"id": RUN, "overrides": {}}],
                                                      "swept": {}, "engine": None}))
    (root / "attempts.json").write_text(json.dumps({RUN: {"result": "finished", "error": None}}))
    return root


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def refused(capsys, argv: list[str], root: Path) -> str:
    before = snapshot(root)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert snapshot(root) == before
    return lines[0]


REPORT = f"runs/{RUN}/report.json"
BAD_FILES = {  # file -> content: (what the one line must say)
    "experiment-truncated": ("experiment.json", b'{"name": "e", "ru', "experiment.json: not valid JSON"),
    "experiment-list": ("experiment.json", b"[1, 2]", "experiment.json: expected a JSON object"),
    "experiment-empty-object": ("experiment.json", b"{}", "experiment.json: runs:"),
    "experiment-runs-not-jobs": ("experiment.json", b'{"runs": [1]}', "experiment.json: runs:"),
    "experiment-swept-a-path": ("experiment.json", b'{"runs": [], "swept": {"../../x": [1]}}',
                                "is not a profile key"),
    "attempts-truncated": ("attempts.json", b'{"a": {"res', "attempts.json: not valid JSON"),
    "attempts-list": ("attempts.json", b"[]", "attempts.json: expected a JSON object"),
    "attempts-entry-number": ("attempts.json", b'{"a": 3}', "attempts.json: a:"),
    "report-truncated": (REPORT, b'{"curriculum": "dev', "report.json: not valid JSON"),
    "report-list": (REPORT, b"[]", "report.json: expected a JSON object"),
    "report-empty-object": (REPORT, b"{}", "report.json: not a run report"),
    "config-list": (f"runs/{RUN}/config.json", b"[]", "config.json: expected a JSON object"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_file_is_one_line_naming_it(case, tmp_path, capsys):
    root = experiment(tmp_path / "exp")
    rel, data, says = BAD_FILES[case]
    (root / rel).write_bytes(data)
    assert says in refused(capsys, ["experiment", "report", str(root)], tmp_path)


@pytest.mark.parametrize("edit", ["no-stages", "stages-empty", "networks-list", "curve-text", "seed-text"])
def test_a_report_edited_out_of_shape_is_one_line(edit, tmp_path, capsys):
    root = experiment(tmp_path / "exp")
    path = root / REPORT
    report = json.loads(path.read_text())
    match edit:
        case "no-stages":
            del report["stages"]
        case "stages-empty":
            report["stages"] = []
        case "networks-list":
            report["networks"] = [1]
        case "curve-text":
            report["comparison"]["direct"] = ["x"]
        case "seed-text":
            report["seed"] = "zero"
    path.write_text(json.dumps(report))
    assert "report.json: not a run report" in refused(capsys, ["experiment", "report", str(root)], tmp_path)


@pytest.mark.parametrize("name", ["results.md", "results.json"])
def test_results_it_did_not_write_are_not_overwritten(name, tmp_path, capsys):
    root = experiment(tmp_path / "exp")
    (root / name).write_text("my own notes\n")
    line = refused(capsys, ["experiment", "report", str(root)], tmp_path)
    assert f"{name}: not written by devlearn experiment report" in line


def test_its_own_results_are_rewritten_and_out_elsewhere(tmp_path, capsys):
    root = experiment(tmp_path / "exp")
    assert main(["experiment", "report", str(root)]) == 0
    first = (root / "results.json").read_text()
    assert main(["experiment", "report", str(root)]) == 0  # its own files: rewritten
    assert json.loads((root / "results.json").read_text())["groups"] == json.loads(first)["groups"]
    before = snapshot(root)
    assert main(["experiment", "report", str(root), "--out", str(tmp_path / "elsewhere")]) == 0
    assert snapshot(root) == before and (tmp_path / "elsewhere" / "results.md").is_file()


def test_figures_a_file_and_an_unwritable_out(tmp_path, capsys):
    root = experiment(tmp_path / "exp")
    (root / "figures").write_text("not a folder")
    assert "figures: is a file" in refused(capsys, ["experiment", "report", str(root)], tmp_path)
    (root / "figures").unlink()
    assert "is a file" in refused(capsys, ["experiment", "report", str(root), "--out", str(root / REPORT)], tmp_path)
    under_a_file = root / REPORT / "out"  # unwritable for anyone, root too
    line = refused(capsys, ["experiment", "report", str(root), "--out", str(under_a_file)], tmp_path)
    assert f"--out {under_a_file}: cannot write there" in line
