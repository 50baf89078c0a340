"""The ``[emulator]`` table of the emulated robot's TOML (config/emulated.toml): the servo chain's
wire and time model, what it reports, its scheduled faults, and whether a digital twin plays it."""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from backends.serial import SerialConfig
from backends.serial import load_config as load_serial
from robot_hal import ConfigError, RobotDescription
from robot_hal.configfile import bounds, build, read_robot_toml


@dataclass(frozen=True)
class FaultEvent:
    # What strikes (backends/emulated/dynamixel/bus.py ScheduledFault): "overload", "supply_sag" (value:
    # the supply's volts, every servo), "overheat" (value: deg C); "can_silent": the ODrive node
    # `id` neither sends nor hears from then on, a CAN cable pulled (wheels = "odrive");
    # "frozen_camera": both cameras return their last frame from then on (backends/emulated/cameras.py; no id).
    kind: Literal["overload", "supply_sag", "overheat", "can_silent", "frozen_camera"]
    # Emulated seconds after the emulator was built.
    after_s: float = field(metadata=bounds(ge=0.0))
    # The servo's id (can_silent: the node's); -1: every servo on the bus (every node).
    id: int = field(default=-1, metadata=bounds(ge=-1, le=252))
    value: float = field(default=0.0, metadata=bounds(ge=-20.0, le=150.0))


@dataclass(frozen=True)
class EmulatorFaultConfig:
    drop_byte_rate: float = field(default=0.0, metadata=bounds(ge=0.0, le=1.0))
    corrupt_byte_rate: float = field(default=0.0, metadata=bounds(ge=0.0, le=1.0))
    corrupt_packet_rate: float = field(default=0.0, metadata=bounds(ge=0.0, le=1.0))
    # Unplug this servo (its id; -1: none) this many emulated seconds after the emulator was built.
    unplug_id: int = field(default=-1, metadata=bounds(ge=-1, le=252))
    unplug_after_s: float = field(default=0.0, metadata=bounds(ge=0.0))
    # Faults scheduled during the run: [[emulator.faults.events]] tables.
    events: tuple[FaultEvent, ...] = ()


@dataclass(frozen=True)
class EmulatorConfig:
    # "twin": a digital twin (backends/emulated/twin) plays the servos in the sim's PyBullet world, renders the
    # cameras and is the caretaker; "none": the bus alone (cameras from [serial.cameras], the
    # caretaker's requests only logged).
    world: Literal["twin", "none"] = "twin"
    # "host": emulated time advances only with the host's requests (what it sleeps, each transaction's
    # wire time), never with the wall, so a busy host makes a run slower, never different or failed.
    # ODrive wheels on CAN run on it too (their nodes and the driver's supervisor).
    # "wall": the wall clock times time_scale (real time at 1), replies slept until due: the bus
    # benchmark (ODrive wheels: time_scale 1 only, their driver's threads wait on the wall).
    clock: Literal["host", "wall"] = "host"
    # Model the bus's wire time from the baud rate; with clock = "wall", sleep so replies arrive when
    # they would (with "host" the wire time advances the clock instead).
    wire_time: bool = True
    sleep: bool = True
    # Supply voltage (V) and temperature (deg C) the emulated servos report.
    voltage: float = field(default=12.0, metadata=bounds(gt=0.0, le=30.0))
    temperature: int = field(default=32, metadata=bounds(ge=-20, le=120))
    # clock = "wall" only: emulated seconds per wall second, for servos, wheels, the backend's clock and
    # the twin alike (backends/emulated/clock.py): timeouts, the deadman and the watchdog keep their meaning.
    time_scale: float = field(default=1.0, metadata=bounds(gt=0.0, le=100.0))
    # When set, every servo's final state (torque, goals, present values) is written here as JSON when
    # the emulator stops, after the backend's torque-off: evidence for run-level safety tests. With
    # wheels = "odrive" each node's too, as "odrive <node id>" (axis state, input and present velocity).
    # A relative path is from the config file.
    final_state: Path | None = None
    # Servos out of the box: every one id 1 at 57600 bit/s, as `devlearn setup-motors` finds new servos.
    factory_fresh: bool = False
    # Where the servos keep their id and baud rate between runs, as a real servo's EEPROM keeps them
    # across power-offs (JSON, joint -> {id, baud_rate}; written by `devlearn setup-motors`, read by
    # every later run). A relative path is from the config file. None: each run starts afresh.
    eeprom: Path | None = None
    faults: EmulatorFaultConfig = EmulatorFaultConfig()


@dataclass(frozen=True)
class EmulatedRobotConfig:
    """An emulated robot's TOML, read: what the driver reads of it (``backends.serial.load_config``)
    and the ``[emulator]`` table."""

    description: RobotDescription
    serial: SerialConfig
    emulator: EmulatorConfig
    source: Path
    can_table: dict | None = None
    sim_table: dict | None = None


def load_config(path: Path) -> EmulatedRobotConfig:
    """The driver's tables (backends.serial.load_config) and the ``[emulator]`` table of one file."""
    driver = load_serial(path)
    data = read_robot_toml(path)  # again, for the tables only this backend reads
    if driver.backend not in (None, "emulated"):
        raise ConfigError(f"{path}: is a config of the {driver.backend!r} backend, not of the emulated robot "
                          f"(use --backend {driver.backend})")
    # Keys the emulated robot cannot honour are refused, not ignored: the servos are on the
    # emulator's own pseudo-terminal, and only ODrive wheels sit on a CAN bus.
    if "port" in data.get("serial", {}):
        raise ConfigError(f"{path}: serial.port: the emulated robot's servos are on the emulator's own "
                          "pseudo-terminal; remove port (only --backend serial uses it)")
    if driver.can_table is not None and driver.serial.wheels != "odrive":
        raise ConfigError(f'{path}: can: only serial.wheels = "odrive" puts wheels on CAN (here wheels = '
                          f'"{driver.serial.wheels}"); remove the [can] table')
    emulator = build(EmulatorConfig, data.get("emulator", {}), source=str(path), key="emulator")
    if emulator.final_state is not None:
        given = data["emulator"]["final_state"]
        final = emulator.final_state if emulator.final_state.is_absolute() else path.parent / emulator.final_state
        final = final.resolve()
        if Path(given).name in ("", "..") or given.endswith("/") or final.is_dir() or not final.parent.is_dir():
            raise ConfigError(f"{path}: emulator.final_state: {given!r} must name a file in an existing folder "
                              "(e.g. emulator-final.json)")
        emulator = dataclasses.replace(emulator, final_state=final)
    if emulator.eeprom is not None and not emulator.eeprom.is_absolute():
        emulator = dataclasses.replace(emulator, eeprom=(path.parent / emulator.eeprom).resolve())
    return EmulatedRobotConfig(driver.description, driver.serial, emulator, path, driver.can_table, driver.sim_table)


def write_variant(folder: Path, base: Path, **settings: str) -> tuple[Path, Path]:
    """``base`` (an emulated robot's TOML) with each ``key = value`` line of ``settings`` set (a line the
    file has once, commented out or not; each value as TOML text), saved in ``folder`` with the
    emulator's final servo state written beside it: for fault-injection runs and the checks after them.
    Returns (config, final-state file)."""
    final = folder / "final-state.json"
    text = base.read_text()
    for key, value in {"final_state": json.dumps(str(final)), **settings}.items():
        text, n = re.subn(rf"(?m)^#?\s*{key} = .*$", f"{key} = {value}", text)
        if n != 1:
            raise ConfigError(f"{base}: no single '{key} = ' line to set")
    path = folder / "emulated.toml"
    path.write_text(text)
    return path, final
