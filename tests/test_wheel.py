"""The distribution works as a wheel, not only as an editable checkout: every package and every
shipped config is in it, and the CLI run from the unpacked wheel (from another folder) finds its
configs through importlib.resources."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP_LEVEL = {"robot_hal": "robot_hal", "backends": "backends", "devlearn": "devlearn", "calibration": "calibration",
             "config": "devlearn_config", "experiments": "devlearn_experiments"}  # source folder -> import name


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out),
                    str(ROOT)], check=True, capture_output=True, timeout=300)
    (path,) = out.glob("devlearn-*.whl")
    return path


def test_every_package_and_config_file_is_in_the_wheel(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = set()
    for folder, package in TOP_LEVEL.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            expected.add(f"{package}/{init.parent.relative_to(ROOT / folder).as_posix()}/__init__.py"
                         .replace("/./", "/"))
        for data in [*(ROOT / folder).rglob("*.toml"), *(ROOT / folder).rglob("*.urdf")]:
            if "tests" not in data.parts:
                expected.add(f"{package}/{data.relative_to(ROOT / folder).as_posix()}")
    missing = sorted(expected - names)
    assert not missing, f"not in the wheel: {missing}"
    assert "devlearn_config/sim.toml" in names and "devlearn_config/profiles/quick.toml" in names


def test_the_unpacked_wheel_runs_from_another_folder(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    # PYTHONPATH comes before the editable checkout's finder, so everything of devlearn is the wheel's.
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import devlearn, devlearn_config; print(devlearn.__file__); print(devlearn_config.shipped('sim.toml'));"
            "from devlearn.app.cli import main; raise SystemExit(main(['check', '--backend', 'sim']))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    where, config = proc.stdout.splitlines()[:2]
    assert where.startswith(str(site)) and config.startswith(str(site))
    assert "checks passed" in proc.stdout
