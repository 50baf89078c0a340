"""Shipped experiment specs (``*.toml``), installed under the import name ``devlearn_experiments``
(mapped onto this folder in pyproject.toml, as ``devlearn_config`` is onto config/), so that
``devlearn experiment run quick-smoke`` finds the shipped copy from a wheel install too."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def shipped(*parts: str) -> Path:
    """The path of a shipped spec, e.g. ``shipped("quick-smoke.toml")``; ``shipped()`` is the folder."""
    return Path(str(files(__name__).joinpath(*parts)))
