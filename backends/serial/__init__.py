"""The physical robot's backend: Dynamixel Protocol 2.0 servos (head, arm, optionally the wheels) through
``dynamixel-sdk``, ODrive wheels on CAN through ``backends.serial.odrive``, stereo cameras through OpenCV.
It owns its protocol (``tables``) and imports nothing of its emulator; the emulated robot is the
backend ``emulated`` (backends/emulated), which runs this same driver against it."""

from backends.serial.cameras import CameraSource, OpenCVStereoSource, StaticCameraSource, StereoImages
from backends.serial.config import SerialConfig, ServoConfig
from backends.serial.dynamixel.calibration import ServoCalibration, load_calibration, save_calibration
from backends.serial.robot import SerialRobot, camera_source, load_config, servo_calibration

__all__ = [
    "CameraSource",
    "OpenCVStereoSource",
    "SerialConfig",
    "SerialRobot",
    "ServoCalibration",
    "ServoConfig",
    "StaticCameraSource",
    "StereoImages",
    "camera_source",
    "load_calibration",
    "load_config",
    "save_calibration",
    "servo_calibration",
]
