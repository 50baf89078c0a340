"""Options shared by the subcommands that open a robot."""

from __future__ import annotations

import argparse
from pathlib import Path

from robot_hal import backend_names


def add_robot_arguments(parser: argparse.ArgumentParser, default_backend: str | None = "sim") -> None:
    parser.add_argument("--backend", default=default_backend, choices=backend_names(),
                        help=f"robot backend (default: {default_backend})")
    parser.add_argument("--config", type=Path, default=None,
                        help="robot TOML (default: the backend's shipped description, e.g. config/sim.toml)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    parser.add_argument("--gui", action="store_true", help="sim only: open the PyBullet window (needs a display)")


def robot_options(args: argparse.Namespace) -> dict:
    """Backend options from the shared arguments; only what the user set, so backends keep defaults."""
    return {"gui": True} if getattr(args, "gui", False) else {}


def add_fleet_arguments(parser: argparse.ArgumentParser, robots_default: int | None, robots_help: str) -> None:
    parser.add_argument("--robots", type=int, default=robots_default, metavar="N", help=robots_help)
    parser.add_argument("--address", default=None, metavar="HOST:PORT",
                        help="with --robots N: the robots join the Ray cluster there (default: a Ray of this "
                             "run's own on this machine, loopback only)")


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="change one profile key, e.g. --set lcas.phi=0.03 (repeatable; the keys of "
                             "devlearn/runs/profile.py, as an experiment spec's [overrides] names them)")
