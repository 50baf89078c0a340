"""The emulated servos' id and baud rate (and, with ODrive wheels, each node's id), kept in a file
between runs as a real servo keeps them in its EEPROM across power-offs (``[emulator] eeprom``):
``devlearn setup-motors`` writes it, every later run of the emulated robot starts from it."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from backends.serial.config import SerialConfig
from backends.serial.dynamixel import tables as ct
from robot_hal import WHEELS, ConfigError

NODES = "can.motors"  # the key of the ODrive nodes' ids: wheel -> node id
# What a new ODrive (firmware 0.6) answers as: no node id set yet.
UNADDRESSED_NODE = 0x3F


def _read(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (ValueError, OSError) as e:
        raise ConfigError(f"{path}: not an emulated servos' EEPROM file ({e})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: not an emulated servos' EEPROM file (not an object)")
    return data


def load(path: Path, config: SerialConfig) -> dict[str, tuple[int, int]]:
    """joint -> (id, baud code) of the servos the file names; {} when it does not exist yet."""
    if not path.exists():
        return {}
    data = _read(path)
    try:
        out = {}
        for joint, entry in data.items():
            if joint == NODES:
                continue
            if joint not in config.servos:
                raise ValueError(f"{joint}: not a servo of the config")
            dxl_id, code = int(entry["id"]), int(entry["baud_rate"])
            if not 0 <= dxl_id <= ct.MAX_ID or code not in ct.BAUD_RATES:
                raise ValueError(f"{joint}: id {dxl_id} or baud code {code} out of range")
            out[joint] = (dxl_id, code)
    except (ValueError, KeyError, TypeError, AttributeError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: not an emulated servos' EEPROM file ({e})") from None
    return out


def load_nodes(path: Path) -> dict[str, int]:
    """wheel -> ODrive node id, when the file keeps them."""
    if not path.exists():
        return {}
    nodes = _read(path).get(NODES, {})
    if not isinstance(nodes, dict) or set(nodes) - set(WHEELS) or not all(
            isinstance(n, int) and 0 <= n <= UNADDRESSED_NODE for n in nodes.values()):
        raise ConfigError(f"{path}: {NODES}: expected wheel -> node id (0..63), got {nodes!r}")
    return dict(nodes)


def power_on_nodes(eeprom: Path | None, factory_fresh: bool) -> dict[str, int] | None:
    """Each wheel's ODrive node id at power-on: as kept, else unaddressed when new, else None (the
    ids of ``[can.motors]``)."""
    kept = load_nodes(eeprom) if eeprom is not None else {}
    if kept:
        return kept
    return dict.fromkeys(WHEELS, UNADDRESSED_NODE) if factory_fresh else None


def save(path: Path, chain, config: SerialConfig, nodes: Mapping[str, int] | None = None) -> None:
    """Each servo's id and baud code, by joint (the emulator's chain is in the config's order), and the
    wheels' node ids."""
    data: dict = {joint: {"id": servo.get("id"), "baud_rate": servo.get("baud_rate")}
                  for joint, servo in zip(config.servos, chain, strict=True)}
    if nodes:
        data[NODES] = dict(nodes)
    path.write_text(json.dumps(data, indent=1) + "\n")
