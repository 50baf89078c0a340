"""Hardware-abstraction layer: interfaces and shared types only, no backend and no learning."""

from robot_hal.check import Check, ConformanceReport, check_robot
from robot_hal.clock import Clock, ManualClock, WallClock
from robot_hal.devices import Arm, JointGroup, Lifecycle, Oracle, Playground, StereoHead, WheelBase
from robot_hal.errors import (
    CommandError,
    ConfigError,
    ConstraintError,
    DeviceFaultError,
    HalConnectionError,
    HalError,
    HalTimeoutError,
    LifecycleError,
)
from robot_hal.registry import backend_names, create_robot, robot_class
from robot_hal.robot import Robot
from robot_hal.types import (
    ARM_JOINTS,
    HEAD_JOINTS,
    PAPER_NAMES,
    WHEELS,
    CameraModel,
    Clamp,
    CommandResult,
    JointSpec,
    MoveResult,
    Region,
    SafetyCounters,
    StereoCameraModel,
    StereoFrame,
    TactileReading,
    WheelOdometry,
)

__all__ = [
    "ARM_JOINTS", "HEAD_JOINTS", "PAPER_NAMES", "WHEELS", "Arm", "CameraModel", "Check", "Clamp",
    "Clock", "CommandError", "CommandResult", "ConfigError", "ConformanceReport", "ConstraintError",
    "DeviceFaultError", "HalConnectionError", "HalError", "HalTimeoutError", "JointGroup", "JointSpec",
    "Lifecycle", "LifecycleError", "ManualClock", "MoveResult", "Oracle", "Playground", "Region", "Robot",
    "SafetyCounters", "StereoCameraModel", "StereoFrame", "StereoHead", "TactileReading", "WallClock",
    "WheelBase", "WheelOdometry", "backend_names", "check_robot", "create_robot", "robot_class",
]

from robot_hal.description import CameraConfig, HandMarker, RobotDescription  # noqa: E402

__all__ += ["CameraConfig", "HandMarker", "RobotDescription"]
