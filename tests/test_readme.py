"""The README is a front door whose promises hold: short, its HAL example runs as written, every
command it lists exists, and its test command is the one CI runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from devlearn.app.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def test_the_readme_is_a_front_door():
    assert len(README.splitlines()) <= 150
    for link in re.findall(r"\]\(((?:docs/)?[\w./-]+\.md|LICENSE)\)", README):
        assert (ROOT / link).is_file(), f"README links {link}, which does not exist"


def test_the_quick_start_test_command_is_what_ci_runs():
    commands = [b.strip() for b in blocks("sh")]
    assert len(commands) == 2, "the quick start has exactly two commands"
    ci = (ROOT / ".ci" / "run").read_text()
    test_command = commands[1].split("&& ", 1)[1]  # after the venv is made
    assert test_command.replace(".venv/bin/", "") in ci.replace(".venv/bin/", "")
    assert "devlearn --backend sim" in commands[0]


def test_the_hal_example_runs_as_written(tmp_path):
    (example,) = blocks("python")
    assert len([line for line in example.splitlines() if line.strip()]) <= 11
    proc = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Clamp(joint='shoulder'" in proc.stdout


@pytest.mark.parametrize("command", sorted(set(re.findall(r"^\| `devlearn ([\w-]+)", README, flags=re.M))))
def test_every_listed_command_exists_and_has_help(command, capsys):
    assert command in COMMANDS
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_the_map_names_folders_that_exist():
    """The "Where things are" map: every path it names is there, and every backend folder is in it."""
    section = README.split("## Where things are", 1)[1].split("```", 2)[1]
    top = "robot_hal|backends|devlearn|calibration|config|experiments|benchmarks|tests|docs"
    named = set(re.findall(rf"(?<![\w/])((?:{top})/(?:\w+/)*(?:\w+\.py)?)", section))
    assert {"backends/sim/", "backends/serial/", "backends/emulated/", "devlearn/app/"} <= named
    for path in named:
        assert (ROOT / path).exists(), f"README's map names {path}, which does not exist"
    backends = {f"backends/{p.name}/" for p in (ROOT / "backends").iterdir() if (p / "__init__.py").is_file()}
    assert backends <= named, f"backend folders missing from the map: {sorted(backends - named)}"
