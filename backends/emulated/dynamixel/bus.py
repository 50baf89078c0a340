"""A chain of emulated servos behind a pseudo-terminal, answering Dynamixel Protocol 2.0.

The driver under test opens ``emulator.port`` (the pty's slave) exactly as it would open
``/dev/ttyUSB0``; the emulator serves the master side from one selector thread. Wire time is modelled
from the baud rate (10 bits a byte, plus each servo's return delay) and, when ``sleep`` is set, the
replies are written when the last byte would have left a real servo. Servos whose baud rate differs
from the one the host set on the port do not answer (they would only see framing errors).

Faults for tests: ``faults`` (dropped / corrupted bytes or whole status packets, seeded),
``set_hardware_error``, ``unplug`` / ``plug`` (also scheduled: ``unplug_at``), ``block`` (an obstacle
in the servo's way); two servos given the same id collide on the wire.

Time: ``clock`` is the emulator's timeline (the servos move on it); ``time_scale`` says how many of
its seconds pass per wall second, so the modelled wire time is slept as ``wire_time / time_scale``
wall seconds and stays the same length on the emulator's timeline. The digital twin (backends/emulated/twin)
reads and blocks the servos under ``lock``.

Not modelled: profile acceleration (motion is at constant profile velocity), the current and PWM
control modes (accepted, no motion), temperature and supply dynamics (fixed values you can set),
factory reset, fast sync / bulk read, protocol 1.0.
"""

from __future__ import annotations

import logging
import os
import pty
import random
import selectors
import termios
import threading
import time
import tty
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from backends.emulated.dynamixel import protocol as p
from backends.emulated.dynamixel.servo import EmulatedServo, ServoSpec
from backends.serial.dynamixel import tables as ct

log = logging.getLogger("backends.emulated.dynamixel")

# An obstacle this close ahead of a servo pushing toward it holds the servo on it (ticks).
SNAP_TICKS = 4.0

_TERMIOS_BAUD = {
    getattr(termios, f"B{rate}"): rate for rate in ct.BAUD_RATES.values() if hasattr(termios, f"B{rate}")
}


@dataclass
class Faults:
    """Injected transmission faults on the status packets the servos send (the host's side is clean)."""

    drop_byte_rate: float = 0.0  # each status byte lost with this probability
    corrupt_byte_rate: float = 0.0  # each status byte flipped with this probability
    corrupt_packet_rate: float = 0.0  # each status packet gets one flipped byte with this probability
    seed: int = 0
    rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def apply(self, packet: bytes) -> bytes:
        if not (self.drop_byte_rate or self.corrupt_byte_rate or self.corrupt_packet_rate):
            return packet
        out = bytearray()
        for b in packet:
            if self.drop_byte_rate and self.rng.random() < self.drop_byte_rate:
                continue
            if self.corrupt_byte_rate and self.rng.random() < self.corrupt_byte_rate:
                b ^= 1 << self.rng.randrange(8)
            out.append(b)
        if out and self.corrupt_packet_rate and self.rng.random() < self.corrupt_packet_rate:
            i = self.rng.randrange(len(out))
            out[i] ^= 1 << self.rng.randrange(8)
        return bytes(out)


@dataclass(frozen=True)
class ScheduledFault:
    """``kind`` on servo ``dxl_id`` (-1: every servo, as a supply sag hits the whole bus) at emulator
    time ``at``: "overload" (Hardware Error bit 5, torque off), "supply_sag" (input voltage ``value``
    V; outside the servo's voltage limits also bit 0), "overheat" (temperature ``value`` deg C; above
    its Temperature Limit also bit 2, torque off)."""

    at: float
    dxl_id: int
    kind: str
    value: float = 0.0


@dataclass
class BusStats:
    instructions: int = 0
    status_packets: int = 0
    bytes_from_host: int = 0
    bytes_to_host: int = 0
    crc_errors: int = 0
    wire_time_s: float = 0.0  # modelled time the bus was busy (both directions, return delays)

    def reset(self) -> None:
        self.__init__()


class DxlBusEmulator:
    """Servos on one half-duplex bus behind a pty. Use as a context manager or ``start()`` / ``stop()``."""

    def __init__(
        self,
        servos: Iterable[ServoSpec],
        *,
        wire_time: bool = True,
        sleep: bool = True,
        faults: Faults | None = None,
        clock: Callable[[], float] = time.monotonic,
        time_scale: float = 1.0,
        advance: Callable[[float], None] | None = None,
    ):
        if not time_scale > 0:
            raise ValueError(f"emulator: time_scale must be positive, got {time_scale}")
        self.clock = clock
        self.time_scale = float(time_scale)
        # Host-driven time (backends.emulated.clock.HostClock): each transaction advances the clock by its
        # modelled wire time instead of sleeping it.
        self.advance = advance
        self.bytes_handled = 0  # bytes from the host read and acted on since start()
        self.unplug_at: dict[int, float] = {}  # servo id -> emulator time at which it is unplugged
        self.scheduled: list[ScheduledFault] = []  # faults that strike at an emulator time (schedule())
        now = clock()
        # In chain order. Two servos may share an id (a classic bring-up mistake): their replies collide.
        self.chain: list[EmulatedServo] = [EmulatedServo(spec, now) for spec in servos]
        self.wire_time = wire_time
        self.sleep = sleep
        self.faults = faults or Faults()
        self.stats = BusStats()
        self.lock = threading.RLock()
        self._reader = p.PacketReader()
        self._master = self._slave = self._wake_r = self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._running = False
        self.port = ""
        self.error: BaseException | None = None  # what stopped the serving thread, if anything did

    # -- lifecycle -------------------------------------------------------------------------------
    def start(self) -> DxlBusEmulator:
        if self._running:
            return self
        self.bytes_handled = 0
        self._master, self._slave = pty.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="dxl-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if not self._running:
            return
        self._running = False
        os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._thread = None

    def __enter__(self) -> DxlBusEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- faults and inspection -------------------------------------------------------------------
    def servo(self, dxl_id: int) -> EmulatedServo:
        with self.lock:
            for servo in self.chain:
                if servo.dxl_id == dxl_id:
                    return servo
            raise KeyError(f"emulator: no servo {dxl_id}")

    def unplug(self, dxl_id: int) -> None:
        with self.lock:
            self.servo(dxl_id).unplugged = True

    def plug(self, dxl_id: int) -> None:
        with self.lock:
            self.servo(dxl_id).unplugged = False

    def schedule(self, fault: ScheduledFault) -> None:
        """A fault that strikes when the emulator's time reaches ``fault.at`` (checked at each packet)."""
        with self.lock:
            self.scheduled.append(fault)

    def _strike(self, fault: ScheduledFault, now: float) -> None:
        """What the servos do when the fault happens, as X-series firmware does: the alert bit and the
        Hardware Error Status bit, torque off when the Shutdown setting covers it."""
        targets = self.chain if fault.dxl_id < 0 else [self.servo(fault.dxl_id)]
        for servo in targets:
            servo.advance(now)
            if fault.kind == "overload":
                servo.set_hardware_error(ct.HW_OVERLOAD, now)
            elif fault.kind == "supply_sag":
                servo.voltage = fault.value
                low, high = (servo.get(f"{end}_voltage_limit") * ct.VOLTAGE_UNIT for end in ("min", "max"))
                if not low <= fault.value <= high:
                    servo.set_hardware_error(ct.HW_INPUT_VOLTAGE, now)
            elif fault.kind == "overheat":
                servo.temperature = int(fault.value)
                if fault.value > servo.get("temperature_limit"):
                    servo.set_hardware_error(ct.HW_OVERHEATING, now)
            servo.advance(now)  # republish the present values
        log.info("emulator: %s on servo %s at %.2f s", fault.kind, "all" if fault.dxl_id < 0 else fault.dxl_id, now)

    def set_hardware_error(self, dxl_id: int, bits: int) -> None:
        with self.lock:
            self.servo(dxl_id).set_hardware_error(bits, self.clock())

    def block(self, dxl_id: int, at_ticks: float | None, side: int = 0, load: int | None = None,
              now: float | None = None) -> None:
        """Put an obstacle at ``at_ticks`` (None removes it): the servo stops there and pushes.

        ``side`` +1 / -1 stops only motion toward higher / lower ticks (0: both ways); a servo already
        beyond a one-sided obstacle is put back on it (the world holds it there). ``load`` imposes the
        present current while it pushes (raw units, capped at its current limit)."""
        with self.lock:
            servo = self.servo(dxl_id)
            servo.advance(self.clock() if now is None else now)
            servo.obstacle = None if at_ticks is None else float(at_ticks)
            servo.obstacle_side = side if at_ticks is not None else 0
            servo.load = load if at_ticks is not None else None
            if servo.obstacle is not None and side:
                beyond = (servo.position - servo.obstacle) * side
                goal = servo.get("goal_position") - servo.get("homing_offset")
                # Beyond it, or a hair short of it while pushing toward it (the world squeezed a little
                # further than the servo had got): the servo is where the world holds it.
                if beyond > 0 or (beyond > -SNAP_TICKS and (goal - servo.obstacle) * side > 0):
                    servo.position = servo.obstacle
                    servo.velocity = 0.0
                    servo.advance(servo.t)  # republish the present values

    def snapshot(self) -> dict[int, dict[str, int]]:
        """Every servo's torque, mode, goal/present values now (for assertions)."""
        names = (
            "torque_enable",
            "operating_mode",
            "goal_position",
            "present_position",
            "goal_velocity",
            "present_velocity",
            "present_current",
            "hardware_error_status",
            "bus_watchdog",
        )
        with self.lock:
            now = self.clock()
            out = {}
            for servo in self.chain:
                servo.advance(now)
                out[servo.dxl_id] = {n: servo.get(n) for n in names}
            return out

    # -- serving ---------------------------------------------------------------------------------
    def _serve(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._master, selectors.EVENT_READ)
        sel.register(self._wake_r, selectors.EVENT_READ)
        try:
            while self._running:
                for key, _ in sel.select(timeout=0.5):
                    if key.fd == self._wake_r:
                        return
                    try:
                        data = os.read(self._master, 4096)
                    except OSError:  # no one has the slave open: keep waiting
                        time.sleep(0.01)
                        continue
                    self._receive(data)
                    self.bytes_handled += len(data)
        except Exception as e:  # noqa: BLE001 - a dead emulator looks like unplugged servos: say why
            self.error = e
            log.exception("servo emulator on %s stopped", self.port)
        finally:
            sel.close()

    def _receive(self, data: bytes) -> None:
        self.stats.bytes_from_host += len(data)
        host_baud = self._host_baud()
        self._reader.feed(data)
        while True:
            try:
                packet = self._reader.next_packet()
            except p.CrcMismatch as e:
                self.stats.crc_errors += 1
                with self.lock:
                    replies = self._crc_error(e.dxl_id, host_baud)
                self._send(replies, len(e.raw), host_baud)
                continue
            if packet is None:
                return
            self.stats.instructions += 1
            with self.lock:
                replies = self._handle(packet, host_baud)
            self._send(replies, len(packet.raw), host_baud)

    def _host_baud(self) -> int:
        try:
            speed = termios.tcgetattr(self._master)[4]
        except termios.error:
            return 0
        return _TERMIOS_BAUD.get(speed, 0)

    def _send(self, replies: list[tuple[EmulatedServo, bytes]], request_len: int, baud: int) -> None:
        """Write the status packets, each after its servo's return delay, at the modelled wire times.

        The statistics are settled before the first byte goes out, so a host that has its answer
        never sees them change afterwards.
        """
        rate = baud or 1_000_000
        busy = p.wire_seconds(request_len, rate) if self.wire_time else 0.0
        schedule = []
        for servo, packet in _collide(replies):
            if self.wire_time:
                busy += servo.get("return_delay_time") * ct.RETURN_DELAY_UNIT_S
                busy += p.wire_seconds(len(packet), rate)
            out = self.faults.apply(packet)
            schedule.append((busy, out))
            self.stats.status_packets += 1
            self.stats.bytes_to_host += len(out)
        self.stats.wire_time_s += busy
        if self.advance is not None:
            self.advance(busy)  # host-driven time: the bus was busy this long, then the replies are there
            schedule = [(0.0, out) for _, out in schedule]
        start = time.monotonic()
        for due, out in schedule:
            if self.sleep and self.wire_time:
                delay = start + due / self.time_scale - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            try:
                os.write(self._master, out)
            except OSError:
                return

    # -- instructions ----------------------------------------------------------------------------
    def _listening(self, baud: int) -> list[EmulatedServo]:
        """Servos that can hear the host: plugged in and at the host's baud rate."""
        return [
            s
            for s in sorted(self.chain, key=lambda s: s.dxl_id)
            if not s.unplugged and ct.BAUD_RATES.get(s.get("baud_rate")) == baud
        ]

    @staticmethod
    def _status(servo: EmulatedServo, error: int, params: bytes = b"") -> bytes:
        alert = ct.ERR_ALERT if servo.hardware_error else 0
        return p.status(servo.dxl_id, alert | error, params)

    def _crc_error(self, dxl_id: int, baud: int) -> list[tuple[EmulatedServo, bytes]]:
        servo = next((s for s in self._listening(baud) if s.dxl_id == dxl_id), None)
        return [(servo, self._status(servo, ct.ERR_CRC))] if servo else []

    def _handle(self, packet: p.Packet, baud: int) -> list[tuple[EmulatedServo, bytes]]:
        now = self.clock()
        for fault in [f for f in self.scheduled if now >= f.at]:
            self.scheduled.remove(fault)
            self._strike(fault, now)
        for dxl_id, at in list(self.unplug_at.items()):
            if now >= at:
                del self.unplug_at[dxl_id]
                self.servo(dxl_id).unplugged = True
                log.info("emulator: servo %d unplugged (scheduled at %.2f s)", dxl_id, at)
        listening = self._listening(baud)
        by_id: dict[int, list[EmulatedServo]] = {}
        for s in listening:
            by_id.setdefault(s.dxl_id, []).append(s)
        inst, prm = packet.instruction, packet.params
        broadcast = packet.dxl_id == ct.BROADCAST_ID
        targets = listening if broadcast else by_id.get(packet.dxl_id, [])
        if inst not in (ct.SYNC_READ, ct.SYNC_WRITE, ct.BULK_READ, ct.BULK_WRITE):
            for s in targets:
                s.touch(now)
        replies: list[tuple[EmulatedServo, bytes]] = []

        # Status Return Level as it was when the packet arrived (a write to it answers at the old level).
        answers = {id(s): s.get("status_return_level") for s in listening}

        def reply(servo: EmulatedServo, error: int, params: bytes = b"", level: int = 2) -> None:
            if inst == ct.PING or answers[id(servo)] >= level:
                replies.append((servo, self._status(servo, error, params)))

        if inst == ct.PING:
            for s in targets:
                reply(s, 0, s.get("model_number").to_bytes(2, "little") + bytes([s.get("firmware_version")]))
        elif inst == ct.READ:
            if len(prm) != 4:
                return [] if broadcast else [(s, self._status(s, ct.ERR_DATA_LENGTH)) for s in targets]
            addr, length = int.from_bytes(prm[:2], "little"), int.from_bytes(prm[2:], "little")
            if not broadcast:
                for s in targets:
                    error, data = s.read(addr, length)
                    reply(s, error, data, level=1)
        elif inst in (ct.WRITE, ct.REG_WRITE):
            if len(prm) < 3:
                return [] if broadcast else [(s, self._status(s, ct.ERR_DATA_LENGTH)) for s in targets]
            addr = int.from_bytes(prm[:2], "little")
            for s in targets:
                if inst == ct.WRITE:
                    error = s.write(addr, prm[2:], now)
                else:
                    s.registered, error = (addr, prm[2:]), 0
                    s.store("registered_instruction", 1)
                if not broadcast:
                    reply(s, error)
        elif inst == ct.ACTION:
            for s in targets:
                if s.registered is not None:
                    s.write(*s.registered, now)
                    s.registered = None
                    s.store("registered_instruction", 0)
                if not broadcast:
                    reply(s, 0)
        elif inst == ct.REBOOT:
            for s in targets:
                if not broadcast:
                    reply(s, 0)
                s.reboot(now)
        elif inst == ct.SYNC_READ and broadcast and len(prm) >= 5:
            addr, length = int.from_bytes(prm[:2], "little"), int.from_bytes(prm[2:4], "little")
            for dxl_id in prm[4:]:
                for s in by_id.get(dxl_id, ()):
                    s.touch(now)
                    error, data = s.read(addr, length)
                    reply(s, error, data, level=1)
        elif inst == ct.SYNC_WRITE and broadcast and len(prm) >= 4:
            addr, length = int.from_bytes(prm[:2], "little"), int.from_bytes(prm[2:4], "little")
            body = prm[4:]
            for i in range(0, len(body) - length, length + 1):
                for s in by_id.get(body[i], ()):
                    s.touch(now)
                    s.write(addr, body[i + 1 : i + 1 + length], now)
        elif inst == ct.BULK_READ and broadcast:
            for i in range(0, len(prm) - 4, 5):
                for s in by_id.get(prm[i], ()):
                    s.touch(now)
                    error, data = s.read(
                        int.from_bytes(prm[i + 1 : i + 3], "little"),
                        int.from_bytes(prm[i + 3 : i + 5], "little"),
                    )
                    reply(s, error, data, level=1)
        elif inst == ct.BULK_WRITE and broadcast:
            i = 0
            while i + 5 <= len(prm):
                length = int.from_bytes(prm[i + 3 : i + 5], "little")
                for s in by_id.get(prm[i], ()):
                    s.touch(now)
                    s.write(int.from_bytes(prm[i + 1 : i + 3], "little"), prm[i + 5 : i + 5 + length], now)
                i += 5 + length
        elif not broadcast:
            for s in targets:
                reply(s, ct.ERR_INSTRUCTION)
        return replies


def _collide(replies: list[tuple[EmulatedServo, bytes]]) -> list[tuple[EmulatedServo, bytes]]:
    """Servos sharing an id answer at the same time: their bytes overlap on the wire, offset by the
    small difference in their start times (one byte here), and the host receives garbage."""
    out: list[tuple[EmulatedServo, bytes]] = []
    for servo, packet in replies:
        if out and out[-1][0].dxl_id == servo.dxl_id:
            first = out[-1][1]
            late = b"\xff" + packet  # the idle line is high: AND is what two open drivers leave
            size = max(len(first), len(late))
            a, b = first.ljust(size, b"\xff"), late.ljust(size, b"\xff")
            out[-1] = (out[-1][0], bytes(x & y for x, y in zip(a, b, strict=True)))
        else:
            out.append((servo, packet))
    return out
