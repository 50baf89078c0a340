"""PyBullet backend of robot_hal: ``SimRobot`` (registered as backend "sim")."""

from backends.sim.config import DEFAULT_CONFIG, SimConfig, load_config
from backends.sim.playground import SimOracle, SimPlayground
from backends.sim.robot import SimRobot

__all__ = ["DEFAULT_CONFIG", "SimConfig", "SimOracle", "SimPlayground", "SimRobot", "load_config"]
