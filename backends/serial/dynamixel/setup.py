"""Giving a servo its id and the bus's baud rate: find the one servo on the line at whatever id and
rate it has, write the new ones to its EEPROM (torque off), read them back.

A factory-fresh X-series servo is id 1 at 57600 bit/s, so every new servo answers as the same one:
each must be set up alone on the line. ``find_single`` refuses a line with more than one.
"""

from __future__ import annotations

from dataclasses import dataclass

from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import ServoBus
from robot_hal import HalConnectionError

FACTORY_RATE = 57_600
# The rates tried, in turn: the factory default first, then the fast ones a set-up bus uses.
SCAN_RATES = (FACTORY_RATE, *sorted((r for r in ct.BAUD_RATES.values() if r != FACTORY_RATE), reverse=True))


@dataclass(frozen=True)
class FoundServo:
    id: int
    model: int
    baud_rate: int

    def __str__(self) -> str:
        return f"servo id {self.id} ({ct.model_name(self.model)}) at {self.baud_rate} bit/s"


def scan(bus: ServoBus, rates: tuple[int, ...] = SCAN_RATES, window_s: float | None = None) -> list[FoundServo]:
    """The servos at the first rate of ``rates`` at which any answers (a broadcast ping at each).
    Garbled answers (two servos sharing an id) raise HalConnectionError."""
    for rate in rates:
        bus.set_baud_rate(rate)
        found, clean = bus.broadcast_ping(window_s)
        if not clean:
            raise HalConnectionError(
                f"garbled answers at {rate} bit/s: more than one servo shares an id on {bus.port_name} "
                "(new servos are all id 1); connect only one servo")
        if found:
            return [FoundServo(i, model, rate) for i, model in sorted(found.items())]
    return []


def find_single(bus: ServoBus, what: str, window_s: float | None = None) -> FoundServo:
    """The one servo on the line, at any id and rate; HalConnectionError when none or several answer."""
    found = scan(bus, window_s=window_s)
    if not found:
        raise HalConnectionError(f"{what}: no servo answers on {bus.port_name} at any baud rate: is it "
                                 "connected to the adapter and powered (its LED blinks at power-on)?")
    if len(found) > 1:
        ids = ", ".join(str(s.id) for s in found)
        raise HalConnectionError(f"{what}: {len(found)} servos answer (ids {ids} at {found[0].baud_rate} bit/s); "
                                 "connect only one servo and try again")
    return found[0]


def _write_tolerant(bus: ServoBus, dxl_id: int, field: str, value: int) -> None:
    """An id or baud-rate write: the status packet may come from the new id, or at the new rate, where
    the SDK does not hear it; the read-back decides whether the write took."""
    try:
        bus.write(dxl_id, field, value, retries=0)
    except HalConnectionError:
        pass


def assign(bus: ServoBus, servo: FoundServo, new_id: int, new_rate: int) -> FoundServo:
    """Write ``new_id`` and ``new_rate`` into the servo's EEPROM (torque off first: EEPROM is locked
    while torque is on), then read both back at the new id and rate."""
    if not 0 <= new_id <= ct.MAX_ID:
        raise ValueError(f"servo id {new_id} outside 0..{ct.MAX_ID}")
    code = next(c for c, r in ct.BAUD_RATES.items() if r == new_rate)
    bus.set_baud_rate(servo.baud_rate)
    bus.write(servo.id, "torque_enable", 0, check_alert=False)
    if new_id != servo.id:
        _write_tolerant(bus, servo.id, "id", new_id)
    if new_rate != servo.baud_rate:
        _write_tolerant(bus, new_id, "baud_rate", code)
        bus.set_baud_rate(new_rate)
    try:
        model, _ = bus.ping(new_id)
        got_id, got_code = bus.read(new_id, "id", check=False), bus.read(new_id, "baud_rate", check=False)
    except HalConnectionError as e:
        raise HalConnectionError(f"{servo}: no answer as id {new_id} at {new_rate} bit/s after writing them "
                                 f"({e})") from e
    if (got_id, got_code) != (new_id, code):
        raise HalConnectionError(f"{servo}: reads back id {got_id}, baud code {got_code}; wrote id {new_id}, "
                                 f"code {code} ({new_rate} bit/s)")
    return FoundServo(new_id, model, new_rate)


def ping_chain(bus: ServoBus, ids: dict[str, int], rate: int, window_s: float | None = None
               ) -> tuple[dict[str, int | None], dict[int, int]]:
    """At ``rate``: each joint's model (None: no answer), and the ids that answer without being one
    of ``ids`` (a servo left at another id)."""
    bus.set_baud_rate(rate)
    found, _clean = bus.broadcast_ping(window_s)
    models: dict[str, int | None] = {}
    for joint, dxl_id in ids.items():
        try:
            models[joint] = bus.ping(dxl_id)[0]
        except HalConnectionError:
            models[joint] = None
    strangers = {i: m for i, m in found.items() if i not in ids.values()}
    return models, strangers
