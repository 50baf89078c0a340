"""Emulated ODrive nodes on python-can's virtual bus (as ``backends.emulated.dynamixel`` emulates the servos):
the real CAN wheel driver (``backends.serial.odrive``) runs against them in tests. The protocol is the driver's
(``backends.serial.odrive.protocol``); the driver imports nothing of this package."""

from backends.emulated.odrive.nodes import NodeSnapshot, OdriveEmulator

__all__ = ["NodeSnapshot", "OdriveEmulator"]
