"""Backends by name, imported lazily; third parties add theirs through the ``devlearn.backends``
entry-point group (``name = "package.module:RobotClass"``), as python-can registers interfaces."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType

from robot_hal.errors import HalError
from robot_hal.robot import Robot

ENTRY_POINT_GROUP = "devlearn.backends"

# name -> (module, class, what to install when the import fails)
BACKENDS: dict[str, tuple[str, str, str]] = {
    "memory": ("backends.memory", "MemoryRobot", "nothing more (it is part of devlearn)"),
    "sim": ("backends.sim", "SimRobot", "pybullet"),
    "serial": ("backends.serial", "SerialRobot", "dynamixel-sdk pyserial python-can"),
    # The serial driver against its servo emulator on a pty, played in a digital twin (as python-can's "virtual").
    "emulated": ("backends.emulated", "EmulatedRobot", "dynamixel-sdk pyserial pybullet"),
}


def _entry_points() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def backend_names() -> list[str]:
    return sorted(set(BACKENDS) | set(_entry_points()))


def robot_class(name: str) -> type[Robot]:
    """The Robot class registered as ``name``; a clear HalError when unknown or not importable."""
    if name in BACKENDS:
        module_name, class_name, needs = BACKENDS[name]
    else:
        eps = _entry_points()
        if name not in eps:
            raise HalError(f"unknown backend {name!r} (known: {', '.join(backend_names())})")
        module_name, _, class_name = eps[name].partition(":")
        needs = f"the package providing {module_name}"
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise HalError(f"backend {name!r} cannot load ({e}); install {needs}") from e
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, Robot)):
        raise HalError(f"backend {name!r}: {module_name}.{class_name} is not a robot_hal.Robot")
    return cls


def backend_tool(name: str, tool: str) -> ModuleType:
    """A backend's public tool module ``<backend package>.<tool>``, imported lazily: what a program
    needs of a backend beyond its Robot (``backend_tool("serial", "servo_calibrator")``,
    ``backend_tool("sim", "calibration_board")``), without importing the backend by name."""
    if name in BACKENDS:
        package = BACKENDS[name][0]
    elif name in _entry_points():
        package = _entry_points()[name].partition(":")[0]
    else:
        raise HalError(f"unknown backend {name!r} (known: {', '.join(backend_names())})")
    try:
        return importlib.import_module(f"{package}.{tool}")
    except ModuleNotFoundError as e:
        if e.name == f"{package}.{tool}":
            raise HalError(f"backend {name!r} has no {tool}") from None
        raise HalError(f"backend {name!r}: {tool} cannot load ({e})") from e


def create_robot(name: str, config: Path | None = None, *, seed: int = 0, **options) -> Robot:
    """Build (not connect) the robot of backend ``name`` from a config file (None: its default)."""
    return robot_class(name).from_config(config, seed=seed, **options)
