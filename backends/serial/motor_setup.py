"""``devlearn setup-motors``' tool on the physical robot: the servos of a robot.toml given their ids
and the bus's baud rate one at a time (``backends.serial.dynamixel.setup``), then the chain pinged.

With ODrive wheels (``wheels = "odrive"``) each ODrive then gets the node id ``[can.motors]`` names, saved
(``backends.serial.odrive.setup``), one node on the CAN bus at a time.

``SerialRobot.motor_setup()`` hands out a ``MotorSetup``; the conversation (which servo to connect,
Enter) is the app's: it passes an ``ask(text)`` that returns once the person answered, and the tool's
``wiring`` turns each "connect only this servo" into what happens on the bus (a person plugs cables;
the emulated robot's tool plugs emulated servos). Torque is never turned on: it is written off before
each EEPROM write, and the servos stay limp.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from backends.serial.config import SerialConfig
from backends.serial.dynamixel import setup
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import ServoBus
from backends.serial.robot import NO_CONFIG, load_config
from robot_hal import ConfigError, SafetyCounters

Ask = Callable[[str], None]


class Wiring(Protocol):
    def connect(self, joint: str | None, instruction: str) -> None:
        """Return once only ``joint``'s servo is on the line (None: the whole chain)."""


class PersonWiring:
    """A person plugs the cables and answers the prompt."""

    def __init__(self, ask: Ask):
        self.ask = ask

    def connect(self, joint: str | None, instruction: str) -> None:
        self.ask(instruction)


@dataclass(frozen=True)
class ChainReport:
    rate: int
    expected: dict[str, tuple[int, int]]  # joint -> (id, model) the config names
    models: dict[str, int | None]  # joint -> the model that answered at its id (None: none)
    strangers: dict[int, int]  # id -> model of servos that answer at ids the config does not name
    nodes: dict[str, tuple[int, bool]] = field(default_factory=dict)  # ODrive wheel -> (node id, heard)
    stray_nodes: tuple[int, ...] = ()  # node ids heard that [can.motors] does not name

    @property
    def ok(self) -> bool:
        servos = not self.strangers and all(self.models[j] == m for j, (_, m) in self.expected.items())
        return servos and not self.stray_nodes and all(heard for _, heard in self.nodes.values())


class MotorSession:
    """The bus of one robot.toml, open for setting its servos up. ``window_s``: how long a broadcast
    ping listens (None: long enough for every id of a real bus to answer in turn)."""

    def __init__(self, config: SerialConfig, source: str, port: str, window_s: float | None = None,
                 can_config=None, reboot_s: float | None = None):
        self.config = config
        self.source = source
        self.window_s = window_s
        self.bus = ServoBus(port, setup.FACTORY_RATE, {}, SafetyCounters(), config.retries, config.reply_allowance_s)
        self.can_config = can_config  # backends.serial.odrive.CanConfig with ODrive wheels, else None
        self.reboot_s = reboot_s  # how long a rebooting ODrive may be silent (None: a real one's)
        self._can = None

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(self.config.servos)

    @property
    def nodes(self) -> tuple[str, ...]:
        """The wheels on ODrive nodes (none with Dynamixel wheels)."""
        return tuple(self.can_config.motors) if self.can_config is not None else ()

    def _can_bus(self):
        if self._can is None:
            from backends.serial.odrive import open_bus

            self._can = open_bus(self.can_config, only_motors=False)  # new nodes have ids the config lacks
        return self._can

    def find_node(self, wheel: str) -> int:
        from backends.serial.odrive import setup as node_setup

        return node_setup.find_single_node(self._can_bus(), wheel)

    def assign_node(self, wheel: str, node_id: int) -> int:
        from backends.serial.odrive import setup as node_setup

        new = self.can_config.motors[wheel].node_id
        options = {} if self.reboot_s is None else {"reboot_s": self.reboot_s}
        node_setup.assign_node(self._can_bus(), node_id, new, wheel, **options)
        return new

    def close(self) -> None:
        try:
            if self._can is not None:
                self._can.shutdown()
                self._can = None
        finally:
            self.bus.close()

    def find(self, joint: str) -> setup.FoundServo:
        """The one servo on the line, wherever its id and rate are; refuses none, several, or another model."""
        found = setup.find_single(self.bus, joint, self.window_s)
        want = self.config.servos[joint].model
        if found.model != want:
            raise ConfigError(f"{self.source}: serial.servos.{joint}: the servo connected is a "
                              f"{ct.model_name(found.model)} ({found.model}), the config says {ct.model_name(want)} "
                              f"({want}): is it the {joint} servo?")
        return found

    def assign(self, joint: str, found: setup.FoundServo) -> setup.FoundServo:
        """The config's id for ``joint`` and the config's bus rate, written and read back."""
        return setup.assign(self.bus, found, self.config.servos[joint].id, self.config.baud_rate)

    def check_chain(self) -> ChainReport:
        expected = {j: (s.id, s.model) for j, s in self.config.servos.items()}
        models, strangers = setup.ping_chain(self.bus, {j: i for j, (i, _) in expected.items()},
                                             self.config.baud_rate, self.window_s)
        if self.can_config is None:
            return ChainReport(self.config.baud_rate, expected, models, strangers)
        from backends.serial.odrive import setup as node_setup

        heard = node_setup.heard_nodes(self._can_bus())
        nodes = {w: (m.node_id, m.node_id in heard) for w, m in self.can_config.motors.items()}
        stray = tuple(sorted(set(heard) - set(self.can_config.node_ids)))
        return ChainReport(self.config.baud_rate, expected, models, strangers, nodes, stray)


def can_config(config: SerialConfig, can_table: dict | None, source: str):
    """The ``[can]`` table with ODrive wheels, else None."""
    if config.wheels != "odrive":
        return None
    from backends.serial.odrive import CanConfig
    from robot_hal.configfile import build

    if can_table is None:
        raise ConfigError(f'{source}: can: missing table (serial.wheels = "odrive" needs it)')
    return build(CanConfig, can_table, source=source, key="can")


class MotorSetup:
    """The serial backend's setup-motors tool, as ``SerialRobot.motor_setup()`` hands it out."""

    @contextlib.contextmanager
    def session(self, config_path: Path | None, port: str | None = None) -> Iterator[MotorSession]:
        if config_path is None:
            raise ConfigError(NO_CONFIG)
        loaded = load_config(Path(config_path))
        config = loaded.serial
        session = MotorSession(config, str(config_path), port or config.port,
                               can_config=can_config(config, loaded.can_table, str(config_path)))
        session.bus.open()
        try:
            yield session
        finally:
            session.close()

    def wiring(self, session: MotorSession, ask: Ask) -> Wiring:
        return PersonWiring(ask)
