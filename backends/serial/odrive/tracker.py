"""What the bus last said about each ODrive node, kept by a ``can.Notifier`` listener.

The Notifier thread writes (on a scheduling clock there is none: the driver drains the bus
itself); the driver, its supervisor and the doctor read. Each record is an immutable tuple replaced
whole, and a condition wakes anyone waiting for a fresh one.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import can

from backends.serial.odrive import protocol as odrive

log = logging.getLogger("backends.serial.odrive")


@dataclass(frozen=True)
class Stamped:
    """A decoded message, when it arrived (the tracker's clock) and its sequence number per node and kind."""

    value: odrive.Heartbeat | odrive.EncoderEstimates
    stamp: float
    seq: int


class NodeTracker(can.Listener):
    """Latest heartbeat and encoder estimates per node. ``node_ids=None`` tracks every node seen."""

    # A broken bus makes recv() fail at once and the Notifier retries at once; pause instead of spinning.
    ERROR_BACKOFF_S = 0.05

    def __init__(self, node_ids: tuple[int, ...] | None = None, now: Callable[[], float] = time.monotonic):
        self._nodes = None if node_ids is None else frozenset(node_ids)
        self._now = now
        self._cond = threading.Condition()
        self.heartbeats: dict[int, Stamped] = {}
        self.encoders: dict[int, Stamped] = {}
        self.bus_error: Exception | None = None

    # -- Notifier side ----------------------------------------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return
        node, cmd = odrive.split_id(msg.arbitration_id)
        if self._nodes is not None and node not in self._nodes:
            return
        try:
            if cmd == odrive.Cmd.HEARTBEAT:
                self._store(self.heartbeats, node, odrive.decode_heartbeat(msg.data))
            elif cmd == odrive.Cmd.GET_ENCODER_ESTIMATES:
                self._store(self.encoders, node, odrive.decode_encoder_estimates(msg.data))
        except ValueError as e:  # a short frame from a misconfigured node: note it, keep listening
            log.warning("ODrive node %d: %s", node, e)

    def on_error(self, exc: Exception) -> None:
        with self._cond:
            self.bus_error = exc
            self._cond.notify_all()
        time.sleep(self.ERROR_BACKOFF_S)

    def drain(self, bus: can.BusABC) -> None:
        """Take in every frame ``bus`` holds now, without waiting: the Notifier's work, done by the
        caller's thread (on a scheduling clock). A receive error is kept as ``bus_error``."""
        try:
            while (msg := bus.recv(timeout=0)) is not None:
                self.on_message_received(msg)
        except can.CanError as e:
            with self._cond:
                self.bus_error = e
                self._cond.notify_all()

    def _store(self, table: dict[int, Stamped], node: int, value) -> None:
        with self._cond:
            previous = table.get(node)
            table[node] = Stamped(value, self._now(), previous.seq + 1 if previous else 1)
            self._cond.notify_all()

    # -- reader side ------------------------------------------------------------------------------
    def heartbeat(self, node: int) -> Stamped | None:
        return self.heartbeats.get(node)

    def encoder(self, node: int) -> Stamped | None:
        return self.encoders.get(node)

    def seq(self, node: int) -> tuple[int, int]:
        """(heartbeat, encoder) sequence numbers now, to wait for messages newer than a command."""
        hb, enc = self.heartbeats.get(node), self.encoders.get(node)
        return (hb.seq if hb else 0, enc.seq if enc else 0)

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Block until ``predicate()`` holds (re-checked on every tracked message) or ``timeout`` s pass."""
        with self._cond:
            return self._cond.wait_for(lambda: predicate() or self.bus_error is not None, timeout) \
                and predicate()
