"""``devlearn setup-motors`` on the emulated robot: the serial backend's tool against the emulated servo
chain (and ODrive nodes), "connected" as the prompts ask: when the operator answers "connect only the
shoulder servo", only that emulated servo stays on the line. With ``[emulator] factory_fresh = true``
they start as servos out of the box (every one id 1 at 57600 bit/s; ODrives unaddressed, node 63);
what the session writes is kept in ``[emulator] eeprom``, so a later run (``doctor``, ``check``)
finds them as it left them. Each ODrive is an emulator of its own on the virtual channel, so two new
ones may share an id as real ones do."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from backends.emulated import eeprom
from backends.emulated.config import load_config
from backends.emulated.dynamixel import DxlBusEmulator
from backends.emulated.robot import DEFAULT_CONFIG, emulated_bus
from backends.serial import servo_calibration
from backends.serial.motor_setup import Ask, MotorSession, MotorSetup, Wiring, can_config
from robot_hal import ConfigError

if TYPE_CHECKING:
    from backends.emulated.odrive import OdriveEmulator

# The emulator sends every status packet of a broadcast ping at once: no slots to wait for.
BROADCAST_WINDOW_S = 0.02
# An emulated ODrive reboots at once: a few heartbeats tell whether it came back.
REBOOT_S = 0.4


class EmulatorWiring:
    """The operator's hands on the emulated chain: after the answer, only the servo (or ODrive) asked
    for is plugged in; None: every one."""

    def __init__(self, emulator: DxlBusEmulator, joints: tuple[str, ...], nodes: dict[str, OdriveEmulator],
                 ask: Ask):
        self.emulator = emulator
        self.servos = dict(zip(joints, emulator.chain, strict=True))  # the chain is in the config's order
        self.nodes = nodes
        self.ask = ask

    def connect(self, joint: str | None, instruction: str) -> None:
        self.ask(instruction)
        with self.emulator.lock:
            for name, servo in self.servos.items():
                servo.unplugged = joint is not None and name != joint
        for wheel, node in self.nodes.items():
            for node_id in node.node_ids:
                node.set_silent(node_id, joint is not None and wheel != joint)


class EmulatedMotorSession(MotorSession):
    def __init__(self, emulator: DxlBusEmulator, nodes: dict[str, OdriveEmulator], *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.emulator = emulator
        self.emulated_nodes = nodes


class EmulatedMotorSetup(MotorSetup):
    @contextlib.contextmanager
    def session(self, config_path: Path | None, port: str | None = None) -> Iterator[MotorSession]:
        if port is not None:
            raise ConfigError("setup-motors --backend emulated: the emulator's port is its own (no --port)")
        path = Path(config_path) if config_path is not None else DEFAULT_CONFIG
        loaded = load_config(path)
        description, config, emulator = loaded.description, loaded.serial, loaded.emulator
        bus = emulated_bus(description, config, emulator, servo_calibration(description, config, calibrating=True))
        can = can_config(config, loaded.can_table, str(path))
        with contextlib.ExitStack() as stack:
            stack.enter_context(bus)
            nodes = {}
            if can is not None:
                if can.interface != "virtual":
                    raise ConfigError(f'{path}: can.interface: the emulated ODrive nodes are on python-can\'s '
                                      f'virtual bus; set interface = "virtual" (got {can.interface!r})')
                from backends.emulated.odrive import OdriveEmulator  # python-can: only with ODrive wheels

                power_on = eeprom.power_on_nodes(emulator.eeprom, emulator.factory_fresh) or \
                    {w: m.node_id for w, m in can.motors.items()}
                for wheel, node_id in power_on.items():  # each ODrive a device of its own, on the wall clock
                    nodes[wheel] = stack.enter_context(OdriveEmulator(can.channel, (node_id,)))
            session = EmulatedMotorSession(bus, nodes, config, str(path), bus.port, window_s=BROADCAST_WINDOW_S,
                                           can_config=can, reboot_s=REBOOT_S)
            session.bus.open()
            try:
                yield session
            finally:
                session.close()
                if emulator.eeprom is not None:
                    kept = {w: n.node_ids[0] for w, n in nodes.items()}
                    eeprom.save(emulator.eeprom, bus.chain, config, kept)

    def wiring(self, session: EmulatedMotorSession, ask: Ask) -> Wiring:
        return EmulatorWiring(session.emulator, session.joints, session.emulated_nodes, ask)
