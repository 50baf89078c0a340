"""The emulated robot, a backend of its own (``--backend emulated``): the real serial driver
(backends.serial) against the Dynamixel servo emulator (backends.emulated.dynamixel) on a pseudo-terminal,
played in a digital twin (backends.emulated.twin) that renders the cameras and is the caretaker. The one
module allowed to import both the driver and its emulators."""

from backends.emulated.config import EmulatorConfig, EmulatorFaultConfig, load_config
from backends.emulated.robot import DEFAULT_CONFIG, EmulatedRobot, emulated_bus

__all__ = ["DEFAULT_CONFIG", "EmulatedRobot", "EmulatorConfig", "EmulatorFaultConfig", "emulated_bus", "load_config"]
