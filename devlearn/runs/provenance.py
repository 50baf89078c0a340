"""What made a result: the devlearn version and, for a source checkout, the git commit.

Run folders (``config.json``, ``report.json``) and the benchmark tables carry this, so a figure can
be traced to the code that produced it.
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from devlearn import numerics

SOURCE = Path(__file__).resolve().parents[2]  # the checkout (or site-packages) holding devlearn/


def devlearn_version() -> str:
    try:
        return version("devlearn")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


def git_commit(where: Path = SOURCE) -> str | None:
    """The checkout's commit (with ``-dirty`` when files differ from it); None outside a git checkout
    (a wheel install) or without git."""
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True,
                                  timeout=5, check=True).stdout.strip()
        commit = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{commit}-dirty" if dirty else commit


def provenance() -> dict:
    """``{"version", "commit"}`` for run folders."""
    return {"version": devlearn_version(), "commit": git_commit()}


def machine() -> str:
    """One line about the machine a measurement ran on, with the floating-point path it computed on."""
    n = numerics.state()
    path = "pinned" if n["pinned"] else f"native: BLAS {n['blas_core']}{', AVX-512' if n['numpy_avx512'] else ''}"
    return (f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}, "
            f"numerics {path}")


def stamp() -> str:
    """The line every generated result carries: commit, machine, date."""
    p = provenance()
    return (f"devlearn {p['version']}, commit `{p['commit'] or 'none'}`, {machine()}, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
