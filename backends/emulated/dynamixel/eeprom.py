"""The emulated servos' id and baud rate, kept in a file between runs as a real servo keeps them in
its EEPROM across power-offs (``[emulator] eeprom``): ``devlearn setup-motors`` writes it, every later
run of the emulated robot starts its servos from it."""

from __future__ import annotations

import json
from pathlib import Path

from backends.serial.config import SerialConfig
from backends.serial.dynamixel import tables as ct
from robot_hal import ConfigError


def load(path: Path, config: SerialConfig) -> dict[str, tuple[int, int]]:
    """joint -> (id, baud code) of the servos the file names; {} when it does not exist yet."""
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
        out = {}
        for joint, entry in data.items():
            if joint not in config.servos:
                raise ValueError(f"{joint}: not a servo of the config")
            dxl_id, code = int(entry["id"]), int(entry["baud_rate"])
            if not 0 <= dxl_id <= ct.MAX_ID or code not in ct.BAUD_RATES:
                raise ValueError(f"{joint}: id {dxl_id} or baud code {code} out of range")
            out[joint] = (dxl_id, code)
    except (ValueError, KeyError, TypeError, AttributeError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: not an emulated servos' EEPROM file ({e})") from None
    return out


def save(path: Path, chain, config: SerialConfig) -> None:
    """Each servo's id and baud code, by joint (the emulator's chain is in the config's order)."""
    data = {joint: {"id": servo.get("id"), "baud_rate": servo.get("baud_rate")}
            for joint, servo in zip(config.servos, chain, strict=True)}
    path.write_text(json.dumps(data, indent=1) + "\n")
