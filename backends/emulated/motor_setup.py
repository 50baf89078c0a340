"""``devlearn setup-motors`` on the emulated robot: the serial backend's tool against the emulated servo
chain, whose servos are "connected" as the prompts ask: when the operator answers "connect only the
shoulder servo", only that emulated servo stays on the line. With ``[emulator] factory_fresh = true``
they start as servos out of the box (every one id 1 at 57600 bit/s); what the session writes is kept
in ``[emulator] eeprom``, so a later run (``doctor``, ``check``) finds the servos as it left them."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from backends.emulated.config import load_config
from backends.emulated.dynamixel import DxlBusEmulator, eeprom
from backends.emulated.robot import DEFAULT_CONFIG, emulated_bus
from backends.serial import servo_calibration
from backends.serial.motor_setup import Ask, MotorSession, MotorSetup, Wiring
from robot_hal import ConfigError

# The emulator sends every status packet of a broadcast ping at once: no slots to wait for.
BROADCAST_WINDOW_S = 0.02


class EmulatorWiring:
    """The operator's hands on the emulated chain: after the answer, only the servo asked for is plugged in."""

    def __init__(self, emulator: DxlBusEmulator, joints: tuple[str, ...], ask: Ask):
        self.emulator = emulator
        self.servos = dict(zip(joints, emulator.chain, strict=True))  # the chain is in the config's order
        self.ask = ask

    def connect(self, joint: str | None, instruction: str) -> None:
        self.ask(instruction)
        with self.emulator.lock:
            for name, servo in self.servos.items():
                servo.unplugged = joint is not None and name != joint


class EmulatedMotorSession(MotorSession):
    def __init__(self, emulator: DxlBusEmulator, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.emulator = emulator


class EmulatedMotorSetup(MotorSetup):
    @contextlib.contextmanager
    def session(self, config_path: Path | None, port: str | None = None) -> Iterator[MotorSession]:
        if port is not None:
            raise ConfigError("setup-motors --backend emulated: the emulator's port is its own (no --port)")
        path = Path(config_path) if config_path is not None else DEFAULT_CONFIG
        description, config, emulator, _ = load_config(path)
        bus = emulated_bus(description, config, emulator, servo_calibration(description, config, calibrating=True))
        with bus:
            session = EmulatedMotorSession(bus, config, str(path), bus.port, window_s=BROADCAST_WINDOW_S)
            session.bus.open()
            try:
                yield session
            finally:
                session.bus.close()
                if emulator.eeprom is not None:
                    eeprom.save(emulator.eeprom, bus.chain, config)

    def wiring(self, session: EmulatedMotorSession, ask: Ask) -> Wiring:
        return EmulatorWiring(session.emulator, session.joints, ask)
