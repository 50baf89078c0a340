"""Shipped robot descriptions (``*.toml``) and learner profiles (``profiles/``).

Package data, installed under the import name ``devlearn_config`` (see pyproject.toml and
docs/decisions.md); code reaches the files through :func:`shipped`, never through a path
relative to its own source file, so a wheel install finds them too.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def shipped(*parts: str) -> Path:
    """The path of a shipped config file, e.g. ``shipped("sim.toml")``, ``shipped("profiles")``.

    pip installs wheels unpacked, so the resource is a real file on disk.
    """
    return Path(str(files(__name__).joinpath(*parts)))
