"""``probe_nodes``: listen to the CAN bus, read only, and say what each ODrive node reports.

For ``devlearn doctor``: it sends nothing, so it is safe with the wheels on the floor. Nodes that
answer but are not in the config are listed too (a wrong ``node_id`` is the usual mistake).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import can

from backends.serial.odrive import protocol as odrive
from backends.serial.odrive.config import CanConfig, open_bus
from backends.serial.odrive.tracker import NodeTracker
from robot_hal import HalConnectionError


@dataclass(frozen=True)
class NodeStatus:
    node_id: int
    # The wheel this node drives per the config; None for a node heard on the bus but not configured.
    wheel: str | None
    heartbeat_seen: bool
    axis_state: int | None
    axis_error: int | None
    # Seconds since the last heartbeat (None: never heard).
    heartbeat_age_s: float | None
    # Last encoder estimate (motor turns, turns/s), None if none arrived.
    encoder_pos: float | None = None
    encoder_vel: float | None = None

    @property
    def ok(self) -> bool:
        return self.heartbeat_seen and self.axis_error == 0 and self.wheel is not None

    @property
    def axis_state_name(self) -> str:
        return "-" if self.axis_state is None else odrive.describe_axis_state(self.axis_state)

    @property
    def axis_error_text(self) -> str:
        return "-" if self.axis_error is None else odrive.describe_axis_error(self.axis_error)

    def describe(self) -> str:
        """One line, e.g. ``node 1 (m2): idle, axis error 0x00000000 (none), heartbeat 0.04 s ago``."""
        who = f"node {self.node_id}" + (f" ({self.wheel})" if self.wheel else " (not in config)")
        if not self.heartbeat_seen:
            return f"{who}: no heartbeat"
        enc = "no encoder estimates" if self.encoder_pos is None else \
            f"encoder {self.encoder_pos:+.3f} turns {self.encoder_vel:+.3f} turns/s"
        return f"{who}: {self.axis_state_name}, axis error {self.axis_error_text}, " \
               f"heartbeat {self.heartbeat_age_s:.2f} s ago, {enc}"


def node_status(tracker: NodeTracker, config: CanConfig, node_id: int, now: float) -> NodeStatus:
    """The status of one node from what ``tracker`` heard; ``now`` on the tracker's clock."""
    hb, enc = tracker.heartbeat(node_id), tracker.encoder(node_id)
    return NodeStatus(
        node_id=node_id, wheel=config.wheel_of(node_id), heartbeat_seen=hb is not None,
        axis_state=hb.value.axis_state if hb else None, axis_error=hb.value.axis_error if hb else None,
        heartbeat_age_s=now - hb.stamp if hb else None,
        encoder_pos=enc.value.pos if enc else None, encoder_vel=enc.value.vel if enc else None)


def probe_nodes(config: CanConfig, listen_s: float | None = None) -> list[NodeStatus]:
    """Listen for ``listen_s`` (default: ``heartbeat_timeout_s``, at least 0.25 s) and report every
    configured node, then any other node heard. Raises HalConnectionError if the bus cannot be opened."""
    listen_s = max(config.heartbeat_timeout_s, 0.25) if listen_s is None else listen_s
    bus = open_bus(config, only_motors=False)
    tracker = NodeTracker(None)
    try:
        notifier = can.Notifier(bus, [tracker], timeout=0.05)
        try:
            time.sleep(listen_s)
        finally:
            notifier.stop(timeout=1.0)
    finally:
        bus.shutdown()
    if tracker.bus_error is not None:
        raise HalConnectionError(f"{config.where}: bus error while listening ({tracker.bus_error})")
    now = time.monotonic()
    heard = set(tracker.heartbeats) | set(tracker.encoders)
    nodes = list(config.node_ids) + sorted(heard - set(config.node_ids))
    return [node_status(tracker, config, n, now) for n in nodes]


def hints(statuses: list[NodeStatus], config: CanConfig) -> list[str]:
    """What to do about what ``probe_nodes`` found, one line each (empty when all is well)."""
    out = []
    missing = [s for s in statuses if s.wheel is not None and not s.heartbeat_seen]
    stray = [s for s in statuses if s.wheel is None]
    for s in missing:
        out.append(f"node {s.node_id} ({s.wheel}) is silent: check its power, the CAN wiring and 120 ohm "
                   f"termination, that its bit rate matches {config.bitrate or 'the bus'} and that "
                   f"axis.config.can.node_id is {s.node_id}")
    if missing and stray:
        ids = ", ".join(str(s.node_id) for s in stray)
        out.append(f"node(s) {ids} answer but are not configured: is [can.motors] node_id wrong?")
    for s in statuses:
        if s.heartbeat_seen and s.axis_error:
            out.append(f"node {s.node_id}: axis error {s.axis_error_text}; connecting clears it, "
                       "a persistent one needs odrivetool (dump_errors)")
        if s.heartbeat_seen and s.encoder_pos is None:
            out.append(f"node {s.node_id}: no encoder estimates; enable its cyclic encoder message")
        if s.heartbeat_seen and s.axis_state == odrive.AxisState.CLOSED_LOOP_CONTROL:
            out.append(f"node {s.node_id} is in closed loop control: another program may be driving it")
    if not statuses or all(not s.heartbeat_seen for s in statuses):
        out.append(f"nothing heard on {config.where}: is the interface up (ip link set can0 up type can "
                   "bitrate 250000) and the adapter the configured one?")
    return out
