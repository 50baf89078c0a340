"""Hardware-abstraction layer: interfaces and shared types only, no backend and no learning."""

from .check import Check, ConformanceReport, check_robot
from .clock import Clock, ManualClock, WallClock
from .devices import Arm, JointGroup, Lifecycle, Oracle, Playground, StereoHead, WheelBase
from .errors import (
    CommandError,
    ConfigError,
    ConstraintError,
    DeviceFaultError,
    HalConnectionError,
    HalError,
    HalTimeoutError,
    LifecycleError,
)
from .registry import BACKENDS, backend_names, backend_tool, create_robot, robot_class
from .robot import Robot
from .types import (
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
    "ARM_JOINTS", "BACKENDS", "HEAD_JOINTS", "PAPER_NAMES", "WHEELS", "Arm", "CameraModel", "Check", "Clamp",
    "Clock", "CommandError", "CommandResult", "ConfigError", "ConformanceReport", "ConstraintError",
    "DeviceFaultError", "HalConnectionError", "HalError", "HalTimeoutError", "JointGroup", "JointSpec",
    "Lifecycle", "LifecycleError", "ManualClock", "MoveResult", "Oracle", "Playground", "Region", "Robot",
    "SafetyCounters", "StereoCameraModel", "StereoFrame", "StereoHead", "TactileReading", "WallClock",
    "WheelBase", "WheelOdometry", "backend_names", "backend_tool", "check_robot", "create_robot", "robot_class",
]

from .description import CameraConfig, RobotDescription  # noqa: E402

__all__ += ["CameraConfig", "RobotDescription"]
