"""Wheel motors of the physical robot: ODrive axes on CAN ("CAN Simple" protocol, python-can).

``OdriveWheelBase`` is the ``robot_hal.WheelBase`` the serial robot builds when its config says
``wheels = "odrive"``, from a ``[can]`` table read into ``CanConfig``; ``probe_nodes`` is what
``devlearn doctor`` prints. Its emulator, for tests, is ``backends.emulated.odrive``.
"""

from backends.serial.odrive.config import CanConfig, MotorConfig, open_bus
from backends.serial.odrive.doctor import NodeStatus, hints, probe_nodes
from backends.serial.odrive.wheelbase import OdriveWheelBase

__all__ = ["CanConfig", "MotorConfig", "NodeStatus", "OdriveWheelBase", "hints", "open_bus", "probe_nodes"]
