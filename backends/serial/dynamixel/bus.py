"""The servo bus on ``dynamixel-sdk``: bounded retries, status errors as HAL errors, sync read / write.

Every transaction that expects a status packet is retried up to ``retries`` times when the packet
is missing or corrupt (each retry counted in ``counters.retries``), then raises HalConnectionError
naming the servo. A status packet with the alert bit makes the bus read Hardware Error Status and
raise DeviceFaultError; a processing error (access, range, ...) raises DeviceFaultError too.
"""

from __future__ import annotations

import errno
import fcntl
import functools
import logging
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from types import ModuleType
from typing import TYPE_CHECKING

from backends.serial.dynamixel.tables import (
    BY_NAME,
    ERR_ALERT,
    ERROR_NAMES,
    hardware_error_advice,
    hardware_error_meaning,
)
from robot_hal import CommandError, DeviceFaultError, HalConnectionError, SafetyCounters

if TYPE_CHECKING:
    import dynamixel_sdk as sdk
    import serial

log = logging.getLogger("backends.serial")

# After a failed transaction, wait for the bus to be quiet this long before retrying, so late
# replies to the failed request are not taken for replies to the retry.
DRAIN_QUIET_S = 0.002
DRAIN_MAX_S = 0.05
# How long one read of the port may block waiting for bytes (s); well below the SDK's packet timeout.
READ_POLL_S = 0.0005
# A status packet is given up this soon (s) once the other end says it has answered everything and no
# byte is waiting (``ServoBus.replies_done``): the slack covers the pty handing the bytes over.
REPLIES_DONE_QUIET_S = 0.02


@functools.cache
def dynamixel() -> ModuleType:
    """dynamixel-sdk, imported when the first bus is made, not with the backend: it pulls in pyserial,
    whose POSIX half needs termios, and importing the driver (its tables, its config) needs neither."""
    import dynamixel_sdk

    return dynamixel_sdk


@functools.cache
def port_class() -> type:
    """dynamixel-sdk's PortHandler, counting the bytes it sends and waiting ``reply_allowance_ms``
    longer than the SDK's own packet timeout (which assumes a servo answers within 34 ms), or, where
    the other end can say so (``replies_done``), only until every reply has come."""

    class Port(dynamixel().PortHandler):
        bytes_sent = 0
        reply_allowance_ms = 0.0
        replies_done: Callable[[], bool] | None = None
        _quiet_since: float | None = None
        # How long a broadcast ping listens (ms); None: the SDK's time for 252 ids answering in turn.
        broadcast_window_ms: float | None = None

        def writePort(self, packet):  # noqa: N802 - the SDK's names
            written = super().writePort(packet)
            self.bytes_sent += written or 0
            return written

        def setPacketTimeout(self, packet_length):  # noqa: N802
            super().setPacketTimeout(packet_length)
            self.packet_timeout += self.reply_allowance_ms
            self._quiet_since = None

        def setPacketTimeoutMillis(self, msec):  # noqa: N802 - the SDK calls it for a broadcast ping only
            super().setPacketTimeoutMillis(msec if self.broadcast_window_ms is None else self.broadcast_window_ms)
            self.packet_timeout += self.reply_allowance_ms
            self._quiet_since = None

        def isPacketTimeout(self):  # noqa: N802
            if super().isPacketTimeout():
                return True
            if self.replies_done is None or self.getBytesAvailable() or not self.replies_done():
                self._quiet_since = None
                return False
            now = time.monotonic()
            if self._quiet_since is None:
                self._quiet_since = now
            if now - self._quiet_since < REPLIES_DONE_QUIET_S:
                return False
            # Everything sent was answered and nothing more came: the missing bytes were lost.
            self.packet_timeout = 0
            return True

    return Port


def _serial_errors() -> type[Exception]:
    import serial

    return serial.SerialException


def encode(field, value: int, where: str) -> int:
    """``value`` as the unsigned bits of its register; CommandError when it does not fit the register
    (masking it would write another number: 1e12 in a 4-byte limit became 147,612,716)."""
    bits = 8 * field.size
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if field.signed else (0, (1 << bits) - 1)
    value = int(value)
    if not low <= value <= high:
        raise CommandError(f"{where}: {field.name} = {value} does not fit its {field.size}-byte register "
                           f"[{low}, {high}]")
    return value & ((1 << bits) - 1)


def _signed(value: int, size: int) -> int:
    bits = 8 * size
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


class ServoBus:
    """One Dynamixel Protocol 2.0 bus. ``names`` maps servo id -> joint name, for messages."""

    def __init__(
        self, port: str, baud_rate: int, names: Mapping[int, str], counters: SafetyCounters, retries: int = 3,
        reply_allowance_s: float = 0.0,
    ):
        self.port_name = port
        # Extra time a status packet may take beyond the SDK's timeout: 0 on a real bus; an emulator
        # on a busy host answers late, and a late answer taken for a lost one would be retried.
        self.reply_allowance_s = reply_allowance_s
        # Called before every transaction: an emulated robot's twin brings its world up to now there.
        self.before_io: Callable[[], None] | None = None
        # Whether the other end has answered every byte sent so far (an emulator on host time knows);
        # then a status packet still incomplete is lost, not late. None on a real bus.
        self.replies_done: Callable[[], bool] | None = None
        self.baud_rate = baud_rate
        self.names = dict(names)
        self.counters = counters
        self.retries = retries
        self.lost: set[int] = set()  # servos that stopped answering
        self._interrupted = False  # a transaction was cut short: late replies may still arrive
        self.port: sdk.PortHandler | None = None
        self.sdk = dynamixel()
        self.packets = self.sdk.PacketHandler(2.0)

    def describe(self, dxl_id: int) -> str:
        name = self.names.get(dxl_id)
        return f"servo {dxl_id} ({name})" if name else f"servo {dxl_id}"

    # -- port ------------------------------------------------------------------------------------
    def open(self) -> None:
        port = port_class()(self.port_name)
        port.reply_allowance_ms = 1e3 * self.reply_allowance_s
        port.replies_done = self.replies_done
        port.baudrate = self.baud_rate
        try:
            opened = port.openPort()
        except _serial_errors() as e:
            raise HalConnectionError(f"servo bus {self.port_name}: cannot open ({_port_problem(e)})") from e
        except OSError as e:
            raise HalConnectionError(f"servo bus {self.port_name}: cannot open ({e.strerror})") from e
        if not opened:
            raise HalConnectionError(f"servo bus {self.port_name}: baud rate {self.baud_rate} not supported")
        if not lock_port(port):
            port.closePort()
            raise HalConnectionError(f"servo bus {self.port_name}: cannot open ({BUSY_HINT})")
        # The SDK polls a non-blocking port while it waits for a status packet, spinning a core and,
        # in-process with an emulator or the digital twin, starving their threads of the GIL. A short
        # read timeout makes each poll wait in the OS instead; the SDK's own packet timeout still rules.
        port.ser.timeout = READ_POLL_S
        self.port = port

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.closePort()
            finally:
                self.port = None

    @property
    def bytes_sent(self) -> int:
        """Bytes written to the port since it was opened."""
        return self.port.bytes_sent if self.port is not None else 0

    @property
    def is_open(self) -> bool:
        return self.port is not None

    def _require_port(self) -> sdk.PortHandler:
        if self.port is None:
            raise HalConnectionError(f"servo bus {self.port_name}: not open")
        return self.port

    def _drain(self) -> None:
        """Wait until no more bytes arrive, then drop what came: the bus is idle for a clean retry."""
        port = self._require_port()
        deadline = time.monotonic() + DRAIN_MAX_S
        last = port.getBytesAvailable()
        quiet_since = time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(DRAIN_QUIET_S / 4)
            now_available = port.getBytesAvailable()
            if now_available != last:
                last, quiet_since = now_available, time.monotonic()
            elif time.monotonic() - quiet_since >= DRAIN_QUIET_S:
                break
        port.clearPort()

    # -- transactions ----------------------------------------------------------------------------
    @contextmanager
    def _io(self) -> Iterator[sdk.PortHandler]:
        """Around every SDK call: recover from an interrupted one, wrap port I/O errors.

        An exception inside the SDK (SIGTERM, Ctrl-C, a vanished adapter) leaves its ``is_using`` flag
        set, and every later call would then fail with "port busy", including the torque-off on the
        way out; this process owns the port, so the flag is cleared before each call.
        """
        port = self._require_port()
        if self.before_io is not None:
            self.before_io()
        try:
            if self._interrupted:
                self._interrupted = False
                self._drain()
            port.is_using = False
            yield port
        except (_serial_errors(), OSError) as e:
            self._interrupted = True
            raise HalConnectionError(f"servo bus {self.port_name}: I/O failed ({e})") from e
        except BaseException:
            self._interrupted = True
            raise

    def _transact(self, dxl_id: int, what: str, call, retries: int | None = None):
        """Run ``call() -> (value, comm_result, error)`` with retries; returns (value, error byte)."""
        retries = self.retries if retries is None else retries
        last = 0
        for attempt in range(retries + 1):
            if attempt:
                self.counters.retries += 1
                self._drain()
            with self._io() as port:
                value, result, error = call(port)
            if result == self.sdk.COMM_SUCCESS:
                self.lost.discard(dxl_id)
                return value, error
            last = result
        self.lost.add(dxl_id)
        raise HalConnectionError(
            f"{self.describe(dxl_id)} on {self.port_name}: {what}: no valid status packet "
            f"after {retries + 1} tries ({self.packets.getTxRxResult(last).strip()})"
        )

    def _check_error(self, dxl_id: int, what: str, error: int) -> None:
        if error & ERR_ALERT:
            raise self.hardware_fault(dxl_id)
        code = error & 0x7F
        if code:
            raise DeviceFaultError(
                self.describe(dxl_id), f"{what} refused: {ERROR_NAMES.get(code, f'error {code}')}"
            )

    def hardware_fault(self, dxl_id: int) -> DeviceFaultError:
        """The fault a servo with its alert bit set reports (reads Hardware Error Status)."""
        try:
            bits = self.read(dxl_id, "hardware_error_status", check=False)
        except HalConnectionError as e:
            return DeviceFaultError(self.describe(dxl_id), f"hardware alert (status unreadable: {e})")
        return DeviceFaultError(
            self.describe(dxl_id),
            f"hardware error status 0x{bits:02x}: {hardware_error_meaning(bits)}: {hardware_error_advice(bits)}",
        )

    def ping(self, dxl_id: int) -> tuple[int, int]:
        """(model number, firmware version) of a servo that answers."""
        model, _ = self._transact(dxl_id, "ping", lambda port: self.packets.ping(port, dxl_id))
        with self._io() as port:
            firmware, result, _ = self.packets.read1ByteTxRx(
                port, dxl_id, BY_NAME["firmware_version"].address
            )
        return model, firmware if result == self.sdk.COMM_SUCCESS else 0

    def set_baud_rate(self, rate: int) -> None:
        """Talk at another bit rate from now on (a bus scan, or servos just moved to a new rate)."""
        port = self._require_port()
        # Not the SDK's setBaudRate: it reopens the port, dropping its lock and read timeout.
        try:
            port.ser.baudrate = rate
        except (_serial_errors(), ValueError, OSError) as e:
            raise HalConnectionError(f"servo bus {self.port_name}: baud rate {rate} not supported ({e})") from e
        port.baudrate = rate
        port.tx_time_per_byte = (1000.0 / rate) * 10.0
        port.clearPort()
        self.baud_rate = rate

    def broadcast_ping(self, window_s: float | None = None) -> tuple[dict[int, int], bool]:
        """Every servo that answers at the present bit rate: ({id: model number}, clean). ``clean`` is
        False when some answers were garbled (two servos sharing an id collide on the wire).
        ``window_s``: how long to listen (None: the SDK's time for every id to answer in turn)."""
        with self._io() as port:
            port.broadcast_window_ms = None if window_s is None else 1e3 * window_s
            try:
                found, result = self.packets.broadcastPing(port)
            finally:
                port.broadcast_window_ms = None
        if result not in (self.sdk.COMM_SUCCESS, self.sdk.COMM_RX_TIMEOUT, self.sdk.COMM_RX_CORRUPT):
            raise HalConnectionError(f"servo bus {self.port_name}: broadcast ping failed "
                                     f"({self.packets.getTxRxResult(result).strip()})")
        return {i: model for i, (model, _firmware) in found.items()}, result != self.sdk.COMM_RX_CORRUPT

    def read(self, dxl_id: int, field: str, check: bool = True) -> int:
        f = BY_NAME[field]
        reader = {
            1: self.packets.read1ByteTxRx,
            2: self.packets.read2ByteTxRx,
            4: self.packets.read4ByteTxRx,
        }[f.size]
        value, error = self._transact(dxl_id, f"read {field}", lambda port: reader(port, dxl_id, f.address))
        if check:
            self._check_error(dxl_id, f"read {field}", error)
        return _signed(value, f.size) if f.signed else value

    def write(
        self, dxl_id: int, field: str, value: int, check_alert: bool = True, retries: int | None = None
    ) -> None:
        f = BY_NAME[field]
        writer = {
            1: self.packets.write1ByteTxRx,
            2: self.packets.write2ByteTxRx,
            4: self.packets.write4ByteTxRx,
        }[f.size]
        raw = encode(f, value, self.describe(dxl_id))

        def call(port):
            result, error = writer(port, dxl_id, f.address, raw)
            return None, result, error

        _, error = self._transact(dxl_id, f"write {field}={value}", call, retries)
        if not check_alert:
            error &= ~ERR_ALERT
        self._check_error(dxl_id, f"write {field}={value}", error)

    def sync_read(self, ids: Iterable[int], address: int, length: int) -> dict[int, tuple[bytes, int]]:
        """GroupSyncRead: {id: (data, error byte)}. A retry reads only the servos whose status packet
        has not come yet, so on a noisy bus each servo has ``retries`` retries of its own rather than the
        whole chain sharing them; raises naming the servo that never answered."""
        port = self._require_port()
        missing = list(ids)
        out: dict[int, tuple[bytes, int]] = {}
        failed, last = missing[0], 0
        for attempt in range(self.retries + 1):
            if attempt:
                self.counters.retries += 1
                self._drain()
            group = self.sdk.GroupSyncRead(port, self.packets, address, length)
            for i in missing:
                group.addParam(i)
            with self._io():
                result = group.txPacket()
                if result != self.sdk.COMM_SUCCESS:
                    last = result
                    continue
                for i in list(missing):
                    # The group's own rxPacket drops the error byte; read each status through the handler.
                    data, result, error = self.packets.readRx(port, i, length)
                    if result != self.sdk.COMM_SUCCESS or len(data) != length:
                        # The replies after a broken one may be misaligned: they are read again.
                        failed, last = i, result
                        break
                    out[i] = (bytes(data), error)
                    missing.remove(i)
            if not missing:
                self.lost.difference_update(out)
                return out
        self.lost.add(failed)
        raise HalConnectionError(
            f"{self.describe(failed)} on {self.port_name}: sync read: no valid status packet "
            f"after {self.retries + 1} tries ({self.packets.getTxRxResult(last).strip()})"
        )

    def sync_write(self, field: str, values: Mapping[int, int]) -> None:
        """One GroupSyncWrite of ``field`` to every servo in ``values`` (no status packets)."""
        if not values:
            return
        port = self._require_port()
        f = BY_NAME[field]
        group = self.sdk.GroupSyncWrite(port, self.packets, f.address, f.size)
        for dxl_id, value in values.items():
            group.addParam(dxl_id, list(encode(f, value, self.describe(dxl_id)).to_bytes(f.size, "little")))
        with self._io():
            result = group.txPacket()
        if result != self.sdk.COMM_SUCCESS:
            raise HalConnectionError(
                f"servo bus {self.port_name}: sync write {field} failed "
                f"({self.packets.getTxRxResult(result).strip()})"
            )


BUSY_HINT = "port busy: another program (DYNAMIXEL Wizard, ModemManager, a second devlearn) has it open"


def lock_port(port: sdk.PortHandler) -> bool:
    """Take an exclusive advisory lock on the open port; False when another process holds it.
    Two programs driving one bus would interleave their packets, so the second is refused."""
    try:
        fcntl.flock(port.ser.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def _port_problem(e: serial.SerialException) -> str:
    """The reason a port did not open, as one actionable phrase."""
    code = getattr(e, "errno", None)
    text = str(e)
    if code == errno.EACCES or "Permission denied" in text:
        return "permission denied: join the dialout group (sudo usermod -aG dialout $USER) and log in again"
    if code == errno.EBUSY or "busy" in text.lower():
        return BUSY_HINT
    if code == errno.ENOENT or "No such file" in text:
        return "no such device: is the adapter plugged in? (`devlearn doctor` lists the serial ports)"
    return text
