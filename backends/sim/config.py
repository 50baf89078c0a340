"""The ``[sim]`` table of a robot TOML: physics and scene parameters of the PyBullet backend.

Everything the robot description (``[robot]``) does not say. Defaults are what the tests and the
benchmark were measured with; every field has its range and the reason for its value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from devlearn_config import shipped

from robot_hal import ConfigError, RobotDescription
from robot_hal.configfile import bounds, build, read_robot_toml

PACKAGE_DIR = Path(__file__).resolve().parent
DEFAULT_CONFIG = shipped("sim.toml")


@dataclass(frozen=True)
class SimConfig:
    # Physics step (s); 1/240 is PyBullet's tuned default, and friction grasps are stable at it.
    timestep: float = field(default=1 / 240, metadata=bounds(gt=0.0, le=0.01))
    # How often the clock services the wheel deadman while it steps (s); matches the HAL's move period.
    control_period: float = field(default=0.02, metadata=bounds(gt=0.0, le=0.2))
    # Constraint solver iterations per step; 30 holds a pinched ball as well as 50 (under 2 mm of creep
    # over 1,000 babbling moves) at about 1.4x the speed.
    solver_iterations: int = field(default=30, metadata=bounds(ge=5, le=500))
    # Gravity (m/s^2, pointing down).
    gravity: float = field(default=9.81, metadata=bounds(ge=0.0, le=30.0))
    # Floor friction; the driven wheels need grip, toys should not skate.
    floor_friction: float = field(default=1.0, metadata=bounds(ge=0.0, le=5.0))
    # Driven wheel friction (the rear casters are frictionless so the base can turn).
    wheel_friction: float = field(default=1.0, metadata=bounds(ge=0.0, le=5.0))
    # Finger-pad friction; about 2 (with the toy's) holds a 30 g ball at ~10 N.
    finger_friction: float = field(default=2.0, metadata=bounds(ge=0.0, le=10.0))
    # Finger-pad contact stiffness (N/m) and damping (N s/m): a slightly soft pad keeps the squeeze
    # steady, so a held ball does not creep out over hundreds of arm moves (it does with rigid pads).
    finger_contact_stiffness: float = field(default=3000.0, metadata=bounds(gt=0.0))
    finger_contact_damping: float = field(default=30.0, metadata=bounds(gt=0.0))
    # Toy surface friction.
    toy_friction: float = field(default=2.0, metadata=bounds(ge=0.0, le=10.0))
    # Toy rolling friction, so a nudged ball comes to rest instead of rolling away for ever.
    toy_rolling_friction: float = field(default=0.0005, metadata=bounds(ge=0.0, le=0.1))
    # Squeeze of each finger (N); enough to hold a toy, small enough not to launch it.
    gripper_force: float = field(default=10.0, metadata=bounds(gt=0.0, le=100.0))
    # Opening of each finger (m) at the gripper's upper limit: a 8 cm gap for a 5 cm ball.
    finger_travel: float = field(default=0.04, metadata=bounds(gt=0.0, le=0.04))
    # Torque limit of the arm servos (N m); the loaded arm needs about 0.5.
    arm_torque: float = field(default=5.0, metadata=bounds(gt=0.0, le=100.0))
    # Torque limit of the pan-tilt servos (N m).
    head_torque: float = field(default=2.0, metadata=bounds(gt=0.0, le=100.0))
    # Torque limit of the wheel motors (N m); stops the base within a few centimetres.
    wheel_torque: float = field(default=2.0, metadata=bounds(gt=0.0, le=100.0))
    # Position-servo gain (PyBullet positionGain); stiff enough to settle in ~0.1 s after a move.
    servo_gain: float = field(default=0.3, metadata=bounds(gt=0.0, le=1.0))
    # The toy: a 5 cm, 30 g ball, like the paper's.
    toy_radius: float = field(default=0.025, metadata=bounds(gt=0.005, le=0.1))
    toy_mass: float = field(default=0.03, metadata=bounds(gt=0.0, le=1.0))
    # Toy colour (RGB, 0..1). With toy_color_seeded, each seed's toys get a hue of their own (this
    # colour's saturation and value): the learner learns the colour it is shown, so nothing can be
    # tuned to one hue. Seeded hues keep TOY_HUE_GAP from the robot's own blue arm and red fingers.
    toy_color: tuple[float, float, float] = field(default=(1.0, 0.863, 0.0), metadata=bounds(ge=0.0, le=1.0))
    toy_color_seeded: bool = True
    # A ball of the opposite hue, seen but never touched (no collision shape), beside the toys the
    # caretaker puts on the floor: the learner must ignore what is not its toy.
    distractor: bool = True
    # Floor colour: a blue-grey, too grey (saturation 0.3) for any toy colour the learner learns.
    floor_color: tuple[float, float, float] = field(default=(0.35, 0.42, 0.5),
                                                    metadata=bounds(ge=0.0, le=1.0))
    # Smallest gap between scattered toys (m), so they do not start touching.
    toy_gap: float = field(default=0.01, metadata=bounds(ge=0.0, le=0.5))
    # What a real camera adds (backends/sim/camera_noise.py), on by default so that what the learner
    # measures about its looks is real: the lens's blur (Gaussian std, px; without it a rendered edge
    # is one pixel sharp and no noise moves it), per-pixel sensor noise (std, 8-bit levels; a webcam
    # has 1-5), per-frame exposure and per-channel white-balance gains (std, auto-exposure hunting),
    # and the exposure time over which a turning head blurs the image (s). All 0: ideal images.
    camera_optical_blur: float = field(default=0.7, metadata=bounds(ge=0.0, le=5.0))
    camera_sensor_noise: float = field(default=3.0, metadata=bounds(ge=0.0, le=50.0))
    camera_exposure_jitter: float = field(default=0.03, metadata=bounds(ge=0.0, le=0.3))
    camera_white_balance_jitter: float = field(default=0.015, metadata=bounds(ge=0.0, le=0.3))
    camera_exposure_s: float = field(default=0.01, metadata=bounds(ge=0.0, le=0.1))
    # The scene's brightness as the cameras see it (a gain on every channel): 0.6 is a dim room.
    camera_brightness: float = field(default=1.0, metadata=bounds(gt=0.0, le=4.0))
    # Camera clipping planes (m): near below the closest the gripper gets to the lenses, far beyond the room.
    camera_near: float = field(default=0.02, metadata=bounds(gt=0.0, le=1.0))
    camera_far: float = field(default=6.0, metadata=bounds(gt=0.1, le=100.0))
    # Where reset() puts the chassis: x, y (m), yaw (rad) in the world.
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The robot model, relative to the backend package unless absolute.
    urdf: Path = Path("robot.urdf")

    def __post_init__(self) -> None:
        if self.camera_far <= self.camera_near:
            raise ValueError(f"camera_far ({self.camera_far}) must exceed camera_near ({self.camera_near})")
        if self.control_period < self.timestep:
            raise ValueError("control_period must be at least one timestep")
        if not all(math.isfinite(v) for v in self.start_pose):
            raise ValueError("start_pose must be finite")

    @property
    def urdf_path(self) -> Path:
        return self.urdf if self.urdf.is_absolute() else PACKAGE_DIR / self.urdf


@dataclass(frozen=True)
class SimRobotConfig:
    """A sim robot TOML, read: the body (``[robot]``), the simulator (``[sim]``) and the file."""

    description: RobotDescription
    sim: SimConfig
    source: Path


def load_config(path: Path | None = None) -> SimRobotConfig:
    """The robot description and the sim parameters of one TOML file (None: config/sim.toml)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    data = read_robot_toml(path)
    if "robot" not in data:
        raise ConfigError(f"{path}: robot: missing table")
    description = build(RobotDescription, data["robot"], source=str(path), key="robot")
    sim = build(SimConfig, data.get("sim", {}), source=str(path), key="sim")
    if not sim.urdf_path.is_file():
        raise ConfigError(f"{path}: sim.urdf: no such file {sim.urdf_path}")
    return SimRobotConfig(description, sim, path)
