"""The robot aggregate and its lifecycle: connect (read only) -> enable (torque, commands) ->
disable -> close. ``with robot:`` connects and enables, and always disables and closes."""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

from robot_hal.clock import Clock
from robot_hal.devices import Arm, Lifecycle, Oracle, Playground, StereoHead, WheelBase
from robot_hal.errors import ConfigError
from robot_hal.signals import signals_held
from robot_hal.types import JointSpec, SafetyCounters

log = logging.getLogger("robot_hal")


class Robot(ABC):
    """A backend builds ``head``, ``arm``, ``base``, ``playground`` in ``__init__`` with the shared
    ``clock``, ``lifecycle`` and ``counters``, and implements the four lifecycle hooks."""

    backend: ClassVar[str] = "abstract"
    # The backend's shipped robot TOML (used when no config is given) and, where one exists, a URDF
    # of the robot that viewers can pose from joint readings.
    default_config: ClassVar[Path | None] = None
    urdf: Path | None = None
    head: StereoHead
    arm: Arm
    base: WheelBase
    playground: Playground

    def __init__(self, clock: Clock, name: str = "robot"):
        self.clock = clock
        self.name = name
        self.lifecycle = Lifecycle()
        self.counters = SafetyCounters()

    # -- construction -----------------------------------------------------------------------------
    @classmethod
    @abstractmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, **options) -> Robot:
        """Build from a TOML robot description (None: the backend's shipped default)."""

    # -- the backend's tools, reached through its registry entry: robot_class(name).diagnose(...) ----
    @classmethod
    def diagnose(cls, config: Path | None = None, **options):
        """``devlearn doctor``: what answers on the backend's buses against what its config expects
        (read only). Backends with a bus override it; the others have nothing to examine."""
        raise ConfigError(f"doctor: the {cls.backend!r} backend has no bus to examine (use --backend serial "
                          "--config ROBOT.toml, or --backend emulated)")

    @classmethod
    def servo_calibrator(cls):
        """``devlearn calibrate servos``: the backend's servo-calibration tool, an object with
        ``default_output``, ``calibrate``, ``write_calibration`` and ``scripted_operator``."""
        raise ConfigError(f"calibrate servos: --backend {cls.backend} has no servos to calibrate; use --backend serial "
                          "(the real robot) or --backend emulated")

    @classmethod
    def motor_setup(cls):
        """``devlearn setup-motors``: the backend's tool that gives each servo its id and the bus's
        baud rate, an object with ``session(config, port)`` and ``wiring(session, ask)``."""
        raise ConfigError(f"setup-motors: --backend {cls.backend} has no servos to set up; use --backend serial "
                          "(the real robot) or --backend emulated")

    def calibration_board(self, cols: int, rows: int, square: float):
        """A printed chessboard placed in view of the cameras, for ``calibrate stereo --capture``:
        only a simulation has one to place (``place_in_view(pose)``, ``remove()``)."""
        raise ConfigError(f"the simulated chessboard needs the sim backend, not {self.backend!r}")

    # -- backend hooks ----------------------------------------------------------------------------
    @abstractmethod
    def _connect(self) -> None:
        """Open devices, verify them; no torque, no motion. When it fails (or is interrupted), it
        leaves what it may have found or left torqued (a killed run's servos) limp, and released."""

    @abstractmethod
    def _enable(self) -> None:
        """Torque on; commands accepted afterwards."""

    @abstractmethod
    def _disable(self) -> None:
        """Torque off (the wheels are already stopped when this runs)."""

    @abstractmethod
    def _close(self) -> None:
        """Release ports, buses, the physics server."""

    # -- public -----------------------------------------------------------------------------------
    @property
    def state(self) -> str:
        return self.lifecycle.state

    @property
    def oracle(self) -> Oracle | None:
        """Ground truth where it exists (simulation); None on hardware."""
        return None

    @property
    def limits(self) -> dict[str, JointSpec]:
        """All eight: head (pan, tilt), arm (shoulder, elbow, wrist, gripper), wheels (m1, m2)."""
        return {**self.head.specs, **self.arm.specs, **self.base.specs}

    def connect(self) -> None:
        if self.lifecycle.state != "closed":
            return
        self._connect()
        self.lifecycle.state = "connected"

    def enable(self) -> None:
        self.lifecycle.require_connected("enable")
        if self.lifecycle.state == "enabled":
            return
        self._enable()
        self.lifecycle.state = "enabled"

    def disable(self) -> None:
        """Stop the wheels, then torque off. Both are attempted whatever either raises (a
        KeyboardInterrupt or SystemExit too); the first error is raised. A Ctrl-C or SIGTERM arriving
        meanwhile takes effect only once both are done."""
        if self.lifecycle.state == "closed":
            return
        first: BaseException | None = None
        with signals_held():
            # BaseException: signals_held covers the main thread's signals only; a KeyboardInterrupt
            # raised another way (a driver's callback, a test) must not leave the servos torqued.
            try:
                self.base.stop()
            except BaseException as e:  # noqa: BLE001 - torque must go off even if the wheels failed
                first = e
                log.error("disable: stopping wheels failed: %r", e)
            try:
                self._disable()
            except BaseException as e:  # noqa: BLE001 - re-raised below
                first = first or e
                log.error("disable: torque off failed: %r", e)
            self.lifecycle.state = "connected"
        if first is not None:
            raise first

    def close(self) -> None:
        """Disable and release everything; idempotent."""
        if self.lifecycle.state == "closed":
            return
        try:
            self.disable()
        finally:
            try:
                self._close()
            finally:
                self.lifecycle.state = "closed"

    def go_home(self, timeout: float = 5.0) -> bool:
        """Wheels stopped, head and arm at their home poses. True when both got there."""
        self.base.stop()
        head = self.head.move({n: s.home for n, s in self.head.specs.items()}, timeout=timeout)
        arm = self.arm.move({n: s.home for n, s in self.arm.specs.items()}, timeout=timeout)
        return head.reached and arm.reached

    # -- the world between runs of one process ---------------------------------------------------
    def world_state(self) -> dict:
        """JSON-able state of what the backend itself decides (a simulated caretaker's RNG, simulated
        time), saved in a run's checkpoint. A physical world has none: the default is empty."""
        return {}

    def restart_world(self, state: dict) -> None:
        """Put the world into the canonical state ``state`` names (a stage boundary of a run, or a
        resumed run continuing from one), so a resumed run and an uninterrupted one go on alike.
        The default does nothing: a physical world cannot be restarted."""
        return

    def __enter__(self) -> Robot:
        try:
            self.connect()
            self.enable()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()
