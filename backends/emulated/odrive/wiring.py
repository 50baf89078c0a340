"""The ODrive nodes of an emulated robot whose config says ``wheels = "odrive"``: emulated
(``backends.emulated.odrive``) on the ``[can]`` table's virtual channel, one per wheel of
``[can.motors]``, on the robot's clock when it schedules (host time), else on the wall."""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

from backends.emulated.config import FaultEvent
from robot_hal import ConfigError
from robot_hal.configfile import build

if TYPE_CHECKING:
    from backends.emulated.odrive import OdriveEmulator


def emulated_nodes(can_table: dict | None, clock: object, events: Iterable[FaultEvent],
                   source: str, node_ids: Mapping[str, int] | None = None) -> OdriveEmulator:
    """The nodes (not started), with the ``can_silent`` events of ``events`` scheduled on them;
    ``node_ids``: wheel -> the id each node answers as at power-on (default: those of ``[can.motors]``;
    nodes sharing one are one emulated node). python-can is imported here, as the serial robot
    imports it: only when the wheels are ODrives."""
    from backends.emulated.odrive import OdriveEmulator
    from backends.serial.odrive import CanConfig
    from backends.serial.odrive.timeline import SchedulingClock

    if can_table is None:
        raise ConfigError(f'{source}: can: missing table (serial.wheels = "odrive" needs it)')
    config = build(CanConfig, can_table, source=source, key="can")
    if config.interface != "virtual":
        raise ConfigError(f'{source}: can.interface: the emulated robot\'s ODrive nodes are on python-can\'s '
                          f'virtual bus; set interface = "virtual" (got {config.interface!r})')
    scheduling = isinstance(clock, SchedulingClock)
    ids = tuple(dict.fromkeys(node_ids.values())) if node_ids else config.node_ids
    nodes = OdriveEmulator(config.channel, ids, clock=clock if scheduling else None)
    start = clock.now() if scheduling else time.monotonic()
    for event in events:
        if event.kind != "can_silent":
            continue
        if event.id >= 0 and event.id not in config.node_ids:
            raise ConfigError(f"{source}: emulator.faults.events: can_silent: no ODrive node {event.id} in "
                              f"[can.motors] (nodes {', '.join(map(str, config.node_ids))})")
        for node in config.node_ids if event.id < 0 else (event.id,):
            nodes.silent_at[node] = start + event.after_s
    return nodes
