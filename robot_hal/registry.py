"""Backends by name, one way for all: every backend, shipped or a third party's, is an entry point of
the ``devlearn.backends`` group (``name = "package.module:RobotClass"``, as python-can registers
interfaces), imported only when its name is chosen. A backend's tools beyond its robot (the bus
doctor, the servo calibrator) are class-level hooks of that robot class (``Robot.diagnose``,
``Robot.servo_calibrator``), so the registry entry is the only way to reach a backend."""

from __future__ import annotations

from functools import cache
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

from robot_hal.errors import HalError
from robot_hal.robot import Robot

ENTRY_POINT_GROUP = "devlearn.backends"

# What to install when a shipped backend's import fails (a third party's names its own package).
INSTALL_HINTS: dict[str, str] = {
    "memory": "nothing more (it is part of devlearn)",
    "sim": "pybullet",
    "serial": "dynamixel-sdk pyserial python-can",
    "emulated": "dynamixel-sdk pyserial pybullet",
}


@cache
def _entry_points() -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def backend_names() -> list[str]:
    return sorted(_entry_points())


def robot_class(name: str) -> type[Robot]:
    """The Robot class registered as ``name``; a clear HalError when unknown or not importable."""
    eps = _entry_points()
    if name not in eps:
        known = ", ".join(backend_names()) or "none: is devlearn installed? (pip install -e .)"
        raise HalError(f"unknown backend {name!r} (known: {known})")
    needs = INSTALL_HINTS.get(name, f"the package providing {eps[name].module}")
    try:
        cls = eps[name].load()
    except ImportError as e:
        raise HalError(f"backend {name!r} cannot load ({e}); install {needs}") from e
    except AttributeError:
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, Robot)):
        raise HalError(f"backend {name!r}: {eps[name].value} is not a robot_hal.Robot")
    return cls


def create_robot(name: str, config: Path | None = None, *, seed: int = 0, **options) -> Robot:
    """Build (not connect) the robot of backend ``name`` from a config file (None: its default)."""
    return robot_class(name).from_config(config, seed=seed, **options)
