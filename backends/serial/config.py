"""The ``[serial]`` table of a robot TOML: the servo bus, which servo drives which joint, the cameras.
See ``config/robot.example.toml``."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from backends.serial.dynamixel.tables import BAUD_RATES, MODELS
from robot_hal import ARM_JOINTS, HEAD_JOINTS, WHEELS
from robot_hal.configfile import bounds


@dataclass(frozen=True)
class ServoConfig:
    name: str
    # Bus id of the servo (set with DYNAMIXEL Wizard or `devlearn doctor`).
    id: int = field(metadata=bounds(ge=0, le=252))
    # Expected model number, checked at connect (1060 XL430-W250, 1020 XM430-W350, 1030 XM430-W210).
    model: int = 1020

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(
                f"{self.name}: unknown model {self.model} (known: {', '.join(map(str, MODELS))})"
            )


@dataclass(frozen=True)
class CameraSourceConfig:
    # "opencv": real cameras; "static-test-double": a fixed test pattern, for tests and bus-only
    # bring-up. (The emulated robot's twin renders its own view: backends/emulated.)
    kind: Literal["opencv", "static-test-double"] = "opencv"
    # Two devices (left, right indices or paths), or one side-by-side device split in two halves.
    left: int | str = 0
    right: int | str | None = 1
    side_by_side: bool = False
    # Frames grabbed and dropped before each capture (drivers buffer frames that lag the head).
    flush_grabs: int = field(default=1, metadata=bounds(ge=0, le=10))
    # Folder with left.yaml and right.yaml (ROS camera_info, from `devlearn calibrate stereo`), relative to
    # the config file: frames are rectified with it and the head reports its rectified camera model.
    calibration: Path | None = None


def _no_servos() -> Mapping[str, ServoConfig]:
    return types.MappingProxyType({})


@dataclass(frozen=True)
class SerialConfig:
    # Serial device of the bus adapter (/dev/ttyUSB0, /dev/serial/by-id/...).
    port: str = "/dev/ttyUSB0"
    # Bus speed (bit/s); every servo must be set to it.
    baud_rate: int = 1_000_000
    # Which drives the wheels: Dynamixel servos in velocity mode on this bus, or ODrives on CAN ([can]).
    wheels: Literal["dynamixel", "odrive"] = "dynamixel"
    # Head (pan, tilt), arm (shoulder, elbow, wrist, gripper) and, for dynamixel wheels, m1 and m2.
    servos: Mapping[str, ServoConfig] = field(default_factory=_no_servos)
    # Per-joint sign / zero / limits in ticks (JSON or TOML); relative paths are from the config file.
    calibration: Path | None = None
    # A missing or corrupt status packet is retried this many times before the servo counts as gone.
    # 5: with 2.5 % of status packets bad (1 % corrupted, 0.1 % of bytes dropped) one sync read in a
    # few thousand failed all of 4 tries, enough to end an emulated quick run in its second stage.
    retries: int = field(default=5, metadata=bounds(ge=0, le=20))
    # How much longer than dynamixel-sdk's packet timeout (~34 ms) to wait for a status packet (s).
    # 0 on a bus whose adapter has a short latency timer; an emulator sharing a busy host's cores
    # answers late, and a late reply taken for a lost one is retried (a missing servo costs this more).
    reply_allowance_s: float = field(default=0.0, metadata=bounds(ge=0.0, le=5.0))
    # Status return delay written to every servo at connect (microseconds; 0 = fastest bus).
    return_delay_us: int = field(default=0, metadata=bounds(ge=0, le=508))
    # Wheel servos stop by themselves when the host is silent this long (Bus Watchdog, 20 ms units).
    bus_watchdog_s: float = field(default=0.5, metadata=bounds(ge=0.02, le=2.54))
    # Supply window and temperature ceiling: checked at connect, and every health_period_s during a
    # run (one extra sync read of voltage and temperature of every servo; 0 turns the poll off). A
    # reading outside stops the run; one within warn_margin of a limit (V, or deg C) is logged once.
    health_period_s: float = field(default=1.0, metadata=bounds(ge=0.0, le=60.0))
    warn_margin: float = field(default=0.5, metadata=bounds(ge=0.0, le=20.0))
    min_voltage: float = field(default=10.0, metadata=bounds(gt=0.0))
    max_voltage: float = field(default=14.8, metadata=bounds(gt=0.0))
    max_temperature: int = field(default=70, metadata=bounds(gt=0, le=100))
    # Gripper touch: |present current| (raw units: 2.69 mA on XM430, 0.1 % load on XL430) above this.
    touch_current: int = field(default=150, metadata=bounds(gt=0))
    # A present-state read younger than this is reused (the HAL reads before every command); keep it
    # well below the control period, so a loop that sleeps between commands always reads afresh.
    read_cache_s: float = field(default=0.004, metadata=bounds(ge=0.0, le=0.1))
    # Servo speed limit applied as profile velocity: the joint's max_velocity from [robot].
    use_profile_velocity: bool = True
    cameras: CameraSourceConfig = CameraSourceConfig()

    def __post_init__(self) -> None:
        if self.baud_rate not in BAUD_RATES.values():
            raise ValueError(
                f"baud_rate {self.baud_rate} is not a Dynamixel rate "
                f"({', '.join(map(str, BAUD_RATES.values()))})"
            )
        needed = HEAD_JOINTS + ARM_JOINTS + (WHEELS if self.wheels == "dynamixel" else ())
        missing = [n for n in needed if n not in self.servos]
        if missing:
            raise ValueError(f"servos: missing {', '.join(missing)}")
        extra = [n for n in self.servos if n not in needed]
        if extra:
            raise ValueError(f"servos: unknown joint {extra[0]} (expected {', '.join(needed)})")
        ids = [s.id for s in self.servos.values()]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"servos: id {dup[0]} used twice")
        if self.min_voltage >= self.max_voltage:
            raise ValueError("min_voltage must be below max_voltage")

    @property
    def baud_code(self) -> int:
        return next(code for code, rate in BAUD_RATES.items() if rate == self.baud_rate)
