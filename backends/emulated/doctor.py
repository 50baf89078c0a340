"""``devlearn doctor --backend emulated``: the serial doctor against the emulated servo chain (and the
ODrive nodes, with ``wheels = "odrive"``), started for the examination and stopped after it."""

from __future__ import annotations

import contextlib
from pathlib import Path

from backends.emulated import eeprom
from backends.emulated.config import load_config
from backends.emulated.odrive import wiring as can_nodes
from backends.emulated.robot import DEFAULT_CONFIG, emulated_bus
from backends.serial import servo_calibration
from backends.serial.doctor import DoctorReport
from backends.serial.doctor import diagnose as diagnose_bus


def diagnose(config_path: Path | str | None = None, *, port: str | None = None, **options) -> DoctorReport:
    """The emulated robot's bus, as the doctor sees a real one; ``port``: an emulator already serving
    elsewhere (``python -m backends.emulated``) instead of a fresh one. Options as
    ``backends.serial.doctor.diagnose``."""
    path = Path(config_path) if config_path is not None else DEFAULT_CONFIG
    if port is not None:
        return diagnose_bus(path, port=port, **options)
    loaded = load_config(path)
    description, serial = loaded.description, loaded.serial
    with contextlib.ExitStack() as stack:
        emu = stack.enter_context(emulated_bus(description, serial, loaded.emulator,
                                               servo_calibration(description, serial)))
        if serial.wheels == "odrive":  # the doctor listens to them on the wall
            nodes = eeprom.power_on_nodes(loaded.emulator.eeprom, loaded.emulator.factory_fresh)
            stack.enter_context(can_nodes.emulated_nodes(loaded.can_table, None, (), str(path), nodes))
        return diagnose_bus(path, port=emu.port, emulated=True, **options)
