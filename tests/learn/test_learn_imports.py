"""The learner depends only on robot_hal (the contracts in .importlinter check that too, this is the
quick AST form), and rerun is confined to the recording modules that write and read Rerun files."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "devlearn"
RERUN_MODULES = {"recording/rerun_sink.py", "recording/rerun_link.py", "recording/rerun_tries.py"}
MODULES = sorted(p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*.py") if not p.is_relative_to(ROOT / "app"))


def imported(module: str) -> set[str]:
    tree = ast.parse((ROOT / module).read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_the_rooms_are_found():
    assert {"learning/rbf.py", "learning/lcas.py", "perception/vision.py", "runs/checkpoint.py"} <= set(MODULES)


@pytest.mark.parametrize("module", MODULES)
def test_no_backend_imports(module):
    assert not {"backends", "calibration", "tests"} & imported(module)


@pytest.mark.parametrize("module", [m for m in MODULES if m not in RERUN_MODULES])
def test_only_the_recording_imports_rerun(module):
    assert "rerun" not in imported(module)
