"""Giving an ODrive axis the node id ``[can.motors]`` names: hear which node is on the bus (its
heartbeat, every 0.1 s by default), Set_Axis_Node_ID, then save the configuration (Reboot with its
save action, firmware 0.6) and hear the node come back under its new id. One node on the bus at a
time: two new axes may share an id, and their frames could not be told apart."""

from __future__ import annotations

import time

import can

from backends.serial.odrive import protocol as odrive
from robot_hal import HalConnectionError

# Long enough for a few heartbeats at ODrive's default 10 Hz.
LISTEN_S = 0.35
# How long a rebooting node may take to send its first heartbeat again.
REBOOT_S = 3.0


def heard_nodes(bus: can.BusABC, listen_s: float = LISTEN_S) -> dict[int, odrive.Heartbeat]:
    """The last heartbeat of every node heard within ``listen_s``."""
    heard: dict[int, odrive.Heartbeat] = {}
    deadline = time.monotonic() + listen_s
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is None or msg.is_extended_id or msg.is_error_frame:
            continue
        node_id, cmd = odrive.split_id(msg.arbitration_id)
        if cmd == odrive.Cmd.HEARTBEAT:
            try:
                heard[node_id] = odrive.decode_heartbeat(msg.data)
            except ValueError:
                continue
    return heard


def find_single_node(bus: can.BusABC, what: str, listen_s: float = LISTEN_S) -> int:
    """The one node heard. Two new nodes of one id are heard as one (their frames are alike): that is
    why the operator connects one at a time; nodes of different ids are refused."""
    heard = heard_nodes(bus, listen_s)
    if not heard:
        raise HalConnectionError(f"{what}: no ODrive heartbeat on the bus in {listen_s:.2f} s: is it powered, "
                                 "on this CAN bus, at its bit rate, and its heartbeat not switched off?")
    if len(heard) > 1:
        raise HalConnectionError(f"{what}: {len(heard)} ODrive nodes heard (ids {', '.join(map(str, sorted(heard)))}); "
                                 "connect only one to the CAN bus and try again")
    return next(iter(heard))


def _wait_for(bus: can.BusABC, node_id: int, within_s: float) -> bool:
    deadline = time.monotonic() + within_s
    while (left := deadline - time.monotonic()) > 0:
        if node_id in heard_nodes(bus, min(left, LISTEN_S)):
            return True
    return False


def assign_node(bus: can.BusABC, old: int, new: int, where: str, reboot_s: float = REBOOT_S) -> None:
    """Node ``old`` becomes ``new``, saved. The proof it was saved: after a plain reboot more it is
    heard as ``new`` and never as ``old`` (firmware 0.5 does not save over CAN: set it over USB then)."""
    if old == new:
        return
    bus.send(odrive.set_axis_node_id(old, new))
    if not _wait_for(bus, new, 2 * LISTEN_S):
        raise HalConnectionError(f"{where}: ODrive node {old} not heard as node {new} after Set_Axis_Node_ID")
    bus.send(odrive.save_configuration(new))
    if not _wait_for(bus, new, reboot_s):
        raise HalConnectionError(f"{where}: ODrive node {new} not heard again {reboot_s:.1f} s after saving")
    bus.send(odrive.reboot(new))
    heard = heard_nodes(bus, reboot_s)
    if old in heard or new not in heard:
        raise HalConnectionError(f"{where}: after a reboot the ODrive answers as node "
                                 f"{old if old in heard else 'none'}, not {new}: the node id was not saved (on "
                                 "firmware 0.5 set axis.config.can.node_id with odrivetool and save_configuration())")
