"""Emulated ODrive nodes on python-can's virtual bus (as ``backends.dxl_emulator`` emulates the servos):
the real CAN wheel driver (``backends.can``) runs against them in tests. The protocol is the driver's
(``backends.can.odrive``); the driver imports nothing of this package."""

from .nodes import NodeSnapshot, OdriveEmulator

__all__ = ["NodeSnapshot", "OdriveEmulator"]
