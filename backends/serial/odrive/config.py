"""The ``[can]`` table of a robot TOML, and opening the bus it names.

Example (what ``robot_hal.configfile.build(CanConfig, table, source=path, key="can")`` reads)::

    [can]
    interface = "socketcan"      # any python-can interface: socketcan, slcan, pcan, virtual, ...
    channel = "can0"
    bitrate = 250000
    gear_ratio = 1.0             # motor turns per wheel turn
    [can.motors.m1]              # left wheel
    node_id = 0
    direction = 1
    [can.motors.m2]              # right wheel, mounted mirrored
    node_id = 1
    direction = -1
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import can

from backends.serial.odrive import protocol as odrive
from robot_hal import WHEELS, HalConnectionError
from robot_hal.configfile import bounds


@dataclass(frozen=True)
class MotorConfig:
    name: str
    # CAN Simple node id set on the ODrive axis (axis.config.can.node_id).
    node_id: int = field(metadata=bounds(ge=0, le=odrive.MAX_NODE_ID))
    # +1 when positive motor turns drive the wheel forward, -1 when mounted mirrored.
    direction: int = 1

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"motor {self.name}: direction must be 1 or -1, got {self.direction}")


def _default_motors() -> Mapping[str, MotorConfig]:
    # Left and right motors face each other, so forward is +turns on one and -turns on the other.
    return types.MappingProxyType({"m1": MotorConfig("m1", 0, 1), "m2": MotorConfig("m2", 1, -1)})


@dataclass(frozen=True)
class CanConfig:
    # python-can interface name; None lets python-can resolve it (CAN_INTERFACE, ~/can.conf).
    interface: str | None = "socketcan"
    # Interface channel (can0, /dev/ttyACM0@115200, PCAN_USBBUS1, or any name for "virtual").
    channel: str | None = "can0"
    # Bit rate (bit/s); ODrive's default is 250k. socketcan ignores it (set it with `ip link`).
    bitrate: int | None = field(default=250000, metadata=bounds(gt=0))
    # Extra keyword arguments for the interface (e.g. tty_baudrate for slcan).
    options: Mapping[str, Any] = field(default_factory=lambda: types.MappingProxyType({}))
    # Which ODrive node drives which wheel, and its mounting direction.
    motors: Mapping[str, MotorConfig] = field(default_factory=_default_motors)
    # Motor turns per wheel turn (a gearbox between motor and wheel).
    gear_ratio: float = field(default=1.0, metadata=bounds(gt=0.0))
    # ODrive input mode: vel_ramp limits acceleration on the node (controller.config.vel_ramp_rate).
    input_mode: Literal["vel_ramp", "passthrough"] = "vel_ramp"
    # A node whose heartbeat or encoder estimates are older than this is a fault (ODrive: 10 Hz, 100 Hz).
    heartbeat_timeout_s: float = field(default=0.3, metadata=bounds(gt=0.0, le=5.0))
    # How long connect() waits for each node's first heartbeat and encoder estimate.
    connect_timeout_s: float = field(default=1.0, metadata=bounds(gt=0.0, le=30.0))
    # How long enable() waits for closed loop control to be confirmed by the heartbeat.
    state_timeout_s: float = field(default=1.0, metadata=bounds(gt=0.0, le=30.0))
    # Supervisor period: deadman, heartbeat ages, watchdog keep-alive (seconds).
    supervisor_period_s: float = field(default=0.01, metadata=bounds(gt=0.0, le=0.1))
    # While enabled and stopped, zero velocity is re-sent this often to feed the node's watchdog;
    # keep it well below axis.config.watchdog_timeout.
    keepalive_s: float = field(default=0.05, metadata=bounds(gt=0.0, le=1.0))

    def __post_init__(self) -> None:
        if tuple(self.motors) != WHEELS:
            raise ValueError(f"motors: expected {', '.join(WHEELS)} in that order, "
                             f"got {', '.join(self.motors)}")
        ids = [m.node_id for m in self.motors.values()]
        if len(set(ids)) != len(ids):
            raise ValueError(f"motors: node ids must differ, got {ids}")
        if self.keepalive_s < self.supervisor_period_s:
            raise ValueError("keepalive_s must not be shorter than supervisor_period_s")

    @property
    def where(self) -> str:
        """The bus, for messages: ``CAN can0 (socketcan)``."""
        return f"CAN {self.channel or 'default channel'} ({self.interface or 'from python-can config'})"

    @property
    def node_ids(self) -> tuple[int, ...]:
        return tuple(m.node_id for m in self.motors.values())

    def wheel_of(self, node_id: int) -> str | None:
        return next((m.name for m in self.motors.values() if m.node_id == node_id), None)

    def node_name(self, node_id: int) -> str:
        """``ODrive node 1 (m2)``: how a node is named in errors."""
        wheel = self.wheel_of(node_id)
        return f"ODrive node {node_id}" + (f" ({wheel})" if wheel else "")


def open_bus(config: CanConfig, *, only_motors: bool = True) -> can.BusABC:
    """Open the configured bus; any failure becomes a HalConnectionError naming it.

    ``only_motors`` installs acceptance filters for the configured nodes (less load on a busy bus).
    """
    kwargs: dict[str, Any] = dict(config.options)
    for key in ("interface", "channel", "bitrate"):
        value = getattr(config, key)
        if value is not None:
            kwargs[key] = value
    if only_motors:
        kwargs["can_filters"] = [odrive.node_filter(n) for n in config.node_ids]
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError, TypeError) as e:
        raise HalConnectionError(f"{config.where}: cannot open the bus ({e})") from e
