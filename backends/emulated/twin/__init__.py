"""The digital twin of the emulated serial robot: the Dynamixel emulator's joint state played in the
PyBullet world of backends/sim, its camera view rendered for the serial backend, its contacts fed
back to the emulated servos, and a caretaker acting in it. See ``twin.py`` for the coupling."""

from backends.emulated.twin.cameras import TwinCameraSource
from backends.emulated.twin.playground import TwinOracle, TwinPlayground
from backends.emulated.twin.twin import DigitalTwin, TwinWorldView

__all__ = ["DigitalTwin", "TwinCameraSource", "TwinOracle", "TwinPlayground", "TwinWorldView"]
