"""A byte-level emulator of a Dynamixel X-series servo chain (Protocol 2.0) behind a pseudo-terminal.

Shipped in the package so the serial backend, its doctor and its benchmark can run without hardware:
the real driver (``dynamixel-sdk`` on pyserial) opens ``DxlBusEmulator(...).start().port``.
"""

from backends.emulated.dynamixel.bus import BusStats, DxlBusEmulator, Faults, ScheduledFault
from backends.emulated.dynamixel.servo import EmulatedServo, ServoSpec

__all__ = [
    "BusStats",
    "DxlBusEmulator",
    "EmulatedServo",
    "Faults",
    "ScheduledFault",
    "ServoSpec",
]
