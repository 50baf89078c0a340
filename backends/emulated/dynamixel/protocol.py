"""Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, instruction and status packets.

Layout (ROBOTIS e-Manual, protocol 2.0): ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H``
with LEN counting instruction, params and CRC. A status packet is an instruction packet whose
instruction is 0x55 and whose first parameter is the error byte. The CRC covers everything before it,
after stuffing.
"""

from __future__ import annotations

from dataclasses import dataclass

from backends.serial.dynamixel.tables import ERR_ALERT, STATUS  # noqa: F401 - the codes are the driver's

HEADER = b"\xff\xff\xfd\x00"


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """CRC-16 with polynomial 0x8005, initial value 0, not reflected, no final XOR."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in the instruction + parameter bytes, so no header appears inside.

    The two header bytes FF FF that may precede the body are not part of it; a run that starts
    at the body's first bytes is found by scanning the body alone, as the receiver sees it after the
    ID and length fields (which can never be FF FF).
    """
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the 0xFD inserted by ``stuff``."""
    out = bytearray()
    i = 0
    while i < len(body):
        b = body[i]
        out.append(b)
        if (
            b == 0xFD
            and len(out) >= 3
            and out[-3] == 0xFF
            and out[-2] == 0xFF
            and i + 1 < len(body)
            and body[i + 1] == 0xFD
        ):
            i += 1  # skip the stuffing byte
        i += 1
    return bytes(out)


def encode(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete packet (instruction or status) with stuffing and CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([dxl_id, length & 0xFF, length >> 8])
    packet = head + body
    crc = crc16(packet)
    return packet + bytes([crc & 0xFF, crc >> 8])


def status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return encode(dxl_id, STATUS, bytes([error]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """A decoded packet: ``params`` are unstuffed; for a status packet ``params[0]`` is the error byte."""

    dxl_id: int
    instruction: int
    params: bytes
    raw: bytes


class CrcMismatch(ValueError):
    def __init__(self, dxl_id: int, raw: bytes):
        super().__init__(f"CRC mismatch in packet for id {dxl_id}")
        self.dxl_id = dxl_id
        self.raw = raw


class PacketReader:
    """Incremental decoder: feed bytes as they arrive, take whole packets out.

    Garbage before a header is skipped; a packet with a bad CRC is reported by ``next_packet``
    raising ``CrcMismatch`` (and consumed), so a receiver can answer with a CRC error.
    """

    MAX_LENGTH = 1024

    def __init__(self) -> None:
        self.buffer = bytearray()

    def feed(self, data: bytes) -> None:
        self.buffer += data

    def next_packet(self) -> Packet | None:
        buf = self.buffer
        while True:
            start = buf.find(HEADER[:3])
            if start < 0:
                del buf[: max(0, len(buf) - 2)]  # keep a possible partial header
                return None
            if start:
                del buf[:start]
            if len(buf) < 7:
                return None
            if buf[3] != 0x00:  # FF FF FD FD is a stuffed run, not a header
                del buf[:1]
                continue
            length = buf[5] | buf[6] << 8
            if length < 3 or length > self.MAX_LENGTH:
                del buf[:1]
                continue
            total = 7 + length
            if len(buf) < total:
                return None
            raw = bytes(buf[:total])
            del buf[:total]
            if crc16(raw[:-2]) != (raw[-2] | raw[-1] << 8):
                raise CrcMismatch(raw[4], raw)
            body = unstuff(raw[7:-2])
            return Packet(raw[4], body[0], body[1:], raw)


def wire_seconds(n_bytes: int, baud: int) -> float:
    """Time ``n_bytes`` take on the wire: 10 bits a byte (start, 8 data, stop)."""
    return n_bytes * 10.0 / baud
