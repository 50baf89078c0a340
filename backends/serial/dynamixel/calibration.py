"""Per-joint servo calibration: the one seam where ticks become radians.

A calibration file (JSON or TOML) maps joint name -> ``{id, sign, zero_ticks, min_ticks, max_ticks}``;
any joint or key it leaves out gets the default: sign +1, 2048 ticks = 0 rad, position limits
just outside the joint's limits from ``[robot]`` (so the servo's own limit is a backstop, not the
first line); the two tick limits come together or not at all. ``calibration/`` writes these files.
A file of any other shape is one ConfigError naming the file and the key.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from robot_hal import ConfigError, JointSpec
from robot_hal.configfile import bounds, build, describe, read_json, read_toml

TICKS_PER_REV = 4096
RAD_PER_TICK = 2 * math.pi / TICKS_PER_REV
# The servo's own position limits sit this far outside the HAL's joint limits (rad).
LIMIT_MARGIN_RAD = 0.05


@dataclass(frozen=True)
class ServoCalibration:
    name: str
    id: int = field(metadata=bounds(ge=0, le=252))
    # +1 when positive ticks turn the joint in its positive direction, -1 when mounted reversed.
    sign: int = 1
    # Ticks read when the joint is at 0 rad: within one turn, where position mode can put it.
    zero_ticks: int = field(default=2048, metadata=bounds(ge=0, le=4095))
    # Servo position limits written to EEPROM (ticks), a backstop behind the HAL's joint limits.
    min_ticks: int = field(default=0, metadata=bounds(ge=0, le=4095))
    max_ticks: int = field(default=4095, metadata=bounds(ge=0, le=4095))

    def __post_init__(self) -> None:
        # No joint name here: configfile.build puts it (and the file) in front.
        if self.sign not in (1, -1):
            raise ValueError(f"sign must be 1 or -1, got {self.sign}")
        if self.min_ticks >= self.max_ticks:
            raise ValueError(f"min_ticks {self.min_ticks} must be below max_ticks {self.max_ticks}")

    def to_radians(self, ticks: float) -> float:
        return self.sign * (ticks - self.zero_ticks) * RAD_PER_TICK

    def to_ticks(self, radians: float) -> int:
        return int(round(self.zero_ticks + self.sign * radians / RAD_PER_TICK))

    def velocity_to_rad_s(self, units: float, unit_rpm: float) -> float:
        return self.sign * units * unit_rpm * 2 * math.pi / 60.0

    def rad_s_to_velocity(self, rad_s: float, unit_rpm: float) -> int:
        return int(round(self.sign * rad_s * 60.0 / (2 * math.pi) / unit_rpm))

    def limits_for(self, spec: JointSpec) -> ServoCalibration:
        """These calibration's tick limits around a joint's radian limits (with the margin)."""
        a = self.to_ticks(spec.lower - LIMIT_MARGIN_RAD)
        b = self.to_ticks(spec.upper + LIMIT_MARGIN_RAD)
        lo, hi = max(0, min(a, b)), min(TICKS_PER_REV - 1, max(a, b))
        if lo >= hi:
            raise ConfigError(
                f"{self.name}: joint limits [{spec.lower}, {spec.upper}] rad fall outside the "
                f"servo's range with zero at {self.zero_ticks} ticks"
            )
        return replace(self, min_ticks=lo, max_ticks=hi)


# The keys of one joint's entry in a calibration file (its name is the entry's key).
FILE_KEYS = tuple(f.name for f in fields(ServoCalibration) if f.name != "name")
TICK_LIMITS = ("min_ticks", "max_ticks")


def _read_file(path: Path) -> object:
    return read_json(path) if path.suffix.lower() == ".json" else read_toml(path)


def load_calibration(
    path: Path | None,
    ids: Mapping[str, int],
    specs: Mapping[str, JointSpec],
    position_joints: tuple[str, ...],
) -> dict[str, ServoCalibration]:
    """Calibration of every servo joint in ``ids``: from ``path`` where given, defaults elsewhere.

    Position joints get tick limits from their joint spec unless the file sets them; wheel servos
    (velocity mode) keep the full range.
    """
    data = _read_file(path) if path is not None else {}
    source = str(path) if path is not None else "<default calibration>"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: (top level): expected an object of joint name -> calibration, got "
                          f"{describe(data)}")
    unknown = sorted(set(data) - set(ids))
    if unknown:
        raise ConfigError(f"{source}: {unknown[0]}: unknown joint (expected one of {', '.join(ids)})")
    out = {}
    for name, dxl_id in ids.items():
        entry = data.get(name, {})
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{source}: {name}: expected an object of {', '.join(FILE_KEYS)}, got {describe(entry)}")
        extra = sorted(set(entry) - set(FILE_KEYS))
        if extra:
            raise ConfigError(f"{source}: {name}.{extra[0]}: unknown key (expected one of: {', '.join(FILE_KEYS)})")
        limits = [k for k in TICK_LIMITS if k in entry]
        if len(limits) == 1:
            other = next(k for k in TICK_LIMITS if k not in entry)
            raise ConfigError(f"{source}: {name}.{other}: missing beside {limits[0]} (give both tick limits, or "
                              "neither and they follow the joint's limits in [robot])")
        cal = build(ServoCalibration, {"id": dxl_id, **entry, "name": name}, source=source, key=name)
        if cal.id != dxl_id:
            raise ConfigError(
                f"{source}: {name}.id: calibration is for servo {cal.id}, the robot config says {dxl_id}"
            )
        if name in position_joints and not limits:
            try:
                cal = cal.limits_for(specs[name])
            except ConfigError as e:
                raise ConfigError(f"{source}: {e}") from None
        out[name] = cal
    return out


def save_calibration(path: Path, calibrations: Mapping[str, ServoCalibration]) -> None:
    """Write a JSON calibration file (what ``calibration/`` produces)."""
    data = {
        n: {
            "id": c.id,
            "sign": c.sign,
            "zero_ticks": c.zero_ticks,
            "min_ticks": c.min_ticks,
            "max_ticks": c.max_ticks,
        }
        for n, c in calibrations.items()
    }
    path.write_text(json.dumps(data, indent=2) + "\n")
