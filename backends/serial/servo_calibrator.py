"""Servo calibration's measurement: each joint's zero offset, direction and range in ticks, recorded
with torque off, and the calibration file they make (``[serial] calibration``).

For every position joint (head, then arm) the operator
1. puts the joint in its zero pose: the zero ticks are read;
2. moves it some way in its positive direction (the convention the robot description uses, as the
   prompt says): the sign of the tick change is the joint's direction;
3. moves it through its whole range: present position is sampled all along and the extremes become
   the servo's position limits (a little inside the mechanical stops).

Samples are unwrapped across the 0/4095 seam (a jump of more than half a turn between two samples is
a wrap, not a motion), so a range that crosses it is seen and warned about: position mode cannot
cross it. Other warnings: a reversed direction (sign -1, which the file records) and one that
differs from the previous calibration, a range that does not cover the joint limits of ``[robot]``.

The interactive flow (the prompts, a person at the terminal) is ``calibration.servo_cli``'s; it gets
a ``ServoCalibrator`` through the registry entry (``robot_class(backend).servo_calibrator()``) and
passes the words of each prompt (``hints``) and an ``Operator``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.calibration import (
    FILE_KEYS,
    RAD_PER_TICK,
    TICKS_PER_REV,
    ServoCalibration,
    save_calibration,
)
from robot_hal import ARM_JOINTS, HEAD_JOINTS, ConfigError, JointSpec
from robot_hal.configfile import read_json, read_toml

JOINTS = HEAD_JOINTS + ARM_JOINTS
# The positive move must change the reading by at least this much to tell the direction (~3.5 deg).
MIN_DIRECTION_TICKS = 40
# Servo limits sit this far inside the extremes the operator reached, off the mechanical stops (~1.1 deg).
STOP_MARGIN_TICKS = 12
# Reads averaged (median) for the zero pose and the positive pose.
POSE_READS = 5

class TickReader(Protocol):
    def read_ticks(self) -> dict[str, int]:
        """Present position (raw ticks) of every position joint."""


class Operator(Protocol):
    def hold(self, joint: str, instruction: str) -> None:
        """Return once the joint is where ``instruction`` says (a person presses Enter)."""

    def move(self, joint: str, instruction: str, sample: Callable[[], None]) -> None:
        """Return once the move ``instruction`` describes is done; call ``sample()`` all along (every
        few tens of milliseconds), so no part of the motion goes unseen."""


@dataclass(frozen=True)
class JointRecord:
    """What was measured for one joint, ticks unwrapped relative to the zero reading."""

    name: str
    zero: int  # raw ticks at the zero pose (0..4095)
    positive: float  # unwrapped ticks at the positive pose
    low: float  # unwrapped extremes over the positive move and the sweep
    high: float
    samples: int


@dataclass(frozen=True)
class ServoCalibrationResult:
    calibrations: dict[str, ServoCalibration]
    records: dict[str, JointRecord]
    warnings: tuple[str, ...]

    def summary(self) -> list[str]:
        lines = []
        for name, cal in self.calibrations.items():
            if name not in self.records:
                continue
            lo, hi = sorted((cal.to_radians(cal.min_ticks), cal.to_radians(cal.max_ticks)))
            lines.append(f"{name:<8} id {cal.id:<3} zero {cal.zero_ticks:>5} ticks  sign {cal.sign:+d}  "
                         f"limits {cal.min_ticks}..{cal.max_ticks} ticks = [{lo:+.3f}, {hi:+.3f}] rad  "
                         f"({self.records[name].samples} samples)")
        return lines


class _Unwrapper:
    """Continuous ticks from readings that wrap at 4096: each step is taken as the shortest way round."""

    def __init__(self, start: int):
        self.value = float(start)
        self.last = start

    def update(self, raw: int) -> float:
        step = (raw - self.last + TICKS_PER_REV // 2) % TICKS_PER_REV - TICKS_PER_REV // 2
        self.last = raw
        self.value += step
        return self.value


def _median_read(reader: TickReader, name: str) -> int:
    return int(round(statistics.median(reader.read_ticks()[name] for _ in range(POSE_READS))))


def record_joint(reader: TickReader, operator: Operator, name: str, hints: tuple[str, str], tries: int = 3,
                 progress: Callable[[str], None] = lambda line: None) -> JointRecord:
    """``hints``: what the zero pose and the positive move are for this joint, in the operator's words."""
    zero_hint, positive_hint = hints
    operator.hold(name, f"{name}: put it in its zero pose ({zero_hint})")
    zero = _median_read(reader, name)
    progress(f"   zero pose reads {zero} ticks")
    unwrap = _Unwrapper(zero)
    extremes = [float(zero), float(zero)]
    count = 0

    def sample() -> None:
        nonlocal count
        value = unwrap.update(reader.read_ticks()[name])
        extremes[0], extremes[1] = min(extremes[0], value), max(extremes[1], value)
        count += 1

    positive = float(zero)
    for attempt in range(tries):
        again = "" if attempt == 0 else f" (it moved only {positive - zero:+.0f} ticks: move it further)"
        operator.move(name, f"{name}: from zero, {positive_hint}, a quarter of its range or so{again}", sample)
        sample()
        positive = unwrap.value
        if abs(positive - zero) >= MIN_DIRECTION_TICKS:
            progress(f"   positive move: {positive - zero:+.0f} ticks, so sign {1 if positive > zero else -1:+d}")
            break
    else:
        raise ConfigError(f"servo calibration: {name}: moved only {positive - zero:+.0f} ticks toward positive "
                          f"(need {MIN_DIRECTION_TICKS}); is servo {name} the one that turned?")
    operator.move(name, f"{name}: now move it slowly through its whole range, to both ends", sample)
    sample()
    progress(f"   range {extremes[0]:.0f}..{extremes[1]:.0f} ticks (unwrapped), {count} samples")
    return JointRecord(name, zero, positive, extremes[0], extremes[1], count)


def fit_joint(record: JointRecord, dxl_id: int, spec: JointSpec, previous: ServoCalibration | None
              ) -> tuple[ServoCalibration, list[str]]:
    """The calibration a record implies, and what the operator should hear about it."""
    name, warnings = record.name, []
    if not 0 <= record.zero <= TICKS_PER_REV - 1:
        # Position mode cannot reach it, and the calibration file would be refused (zero_ticks).
        raise ConfigError(f"servo calibration: {name}: the zero pose reads {record.zero} ticks, beyond one turn "
                          f"(0..{TICKS_PER_REV - 1}); turn the horn so that it reads near 2048 and calibrate again")
    sign = 1 if record.positive > record.zero else -1
    low, high = record.low + STOP_MARGIN_TICKS, record.high - STOP_MARGIN_TICKS
    if low >= high:
        raise ConfigError(f"servo calibration: {name}: the range moved through ({record.high - record.low:.0f} "
                          "ticks) is too small; move the joint to both ends of its range")
    if low < 0 or high > TICKS_PER_REV - 1:
        warnings.append(f"{name}: its range ({low:.0f}..{high:.0f} ticks) crosses the servo's 0/4095 seam, which "
                        f"position mode cannot cross; the limits are cut at the seam. Turn the horn so the zero "
                        f"pose reads near 2048 (it reads {record.zero}) and calibrate again")
        low, high = max(low, 0.0), min(high, TICKS_PER_REV - 1.0)
    cal = ServoCalibration(name, dxl_id, sign, record.zero, int(math.ceil(low)), int(math.floor(high)))
    if sign < 0:
        warnings.append(f"{name}: the servo counts down in the joint's positive direction (mounted reversed); "
                        "recorded as sign -1")
    if previous is not None and previous.sign != sign:
        warnings.append(f"{name}: direction is the opposite of the previous calibration (sign was "
                        f"{previous.sign:+d}): was the servo remounted, or moved the wrong way?")
    reach = sorted((cal.to_radians(cal.min_ticks), cal.to_radians(cal.max_ticks)))
    if reach[0] > spec.lower + RAD_PER_TICK or reach[1] < spec.upper - RAD_PER_TICK:
        warnings.append(f"{name}: it moved over [{reach[0]:+.3f}, {reach[1]:+.3f}] rad, less than its limits "
                        f"[{spec.lower:+.3f}, {spec.upper:+.3f}] in [robot]; narrow those limits or move it "
                        "to both ends")
    return cal, warnings


def calibrate_servos(reader: TickReader, operator: Operator, ids: Mapping[str, int],
                     specs: Mapping[str, JointSpec], hints: Mapping[str, tuple[str, str]],
                     previous: Mapping[str, ServoCalibration] | None = None,
                     joints: tuple[str, ...] = JOINTS, on_joint: Callable[[str], None] | None = None,
                     progress: Callable[[str], None] = lambda line: None) -> ServoCalibrationResult:
    """Record and fit every joint in ``joints``; entries of ``previous`` for other servos (wheels) are kept."""
    previous = dict(previous or {})
    calibrations = {n: c for n, c in previous.items() if n not in joints}
    records, warnings = {}, []
    for name in joints:
        if on_joint is not None:
            on_joint(name)
        record = record_joint(reader, operator, name, hints[name], progress=progress)
        cal, notes = fit_joint(record, ids[name], specs[name], previous.get(name))
        records[name], calibrations[name] = record, cal
        warnings += notes
    return ServoCalibrationResult(calibrations, records, tuple(warnings))


def check_output(path: Path, servos: Collection[str]) -> None:
    """Refuse, before the first prompt, an output that exists and is not a servo calibration file.

    A file counts as one this tool wrote by its shape, not by a marker key: a non-empty table of the
    robot's servo names (``servos``) -> tables of only the calibration keys (id, sign, zero_ticks,
    min_ticks, max_ticks), which is all ``write_calibration`` writes. A marker would need the reader
    to skip it and would make the files written before it (and hand-written ones, which the format
    allows) look foreign; the shape already tells them from a robot TOML, an answers file, anything else.
    """
    if not path.exists() and not path.is_symlink():
        return
    foreign = ConfigError(f"{path}: exists and is not a servo calibration file; refusing to overwrite it "
                          "(give another --out, or remove it)")
    if not path.is_file():
        raise foreign
    try:
        data = read_json(path) if path.suffix.lower() == ".json" else read_toml(path)
    except ConfigError:
        raise foreign from None
    if not isinstance(data, Mapping) or not data or not all(
            name in servos and isinstance(entry, Mapping) and set(entry) <= set(FILE_KEYS)
            for name, entry in data.items()):
        raise foreign


def write_calibration(path: Path, calibrations: Mapping[str, ServoCalibration]) -> Path:
    """JSON (``.json``) or TOML (any other suffix), in the layout ``backends.serial.dynamixel.calibration`` reads."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix.lower() == ".json":
            save_calibration(path, calibrations)
        else:
            lines = ["# Servo calibration written by `devlearn calibrate servos`: ticks, 4096 per turn.", ""]
            for name, c in calibrations.items():
                lines += [f"[{name}]", f"id = {c.id}", f"sign = {c.sign}", f"zero_ticks = {c.zero_ticks}",
                          f"min_ticks = {c.min_ticks}", f"max_ticks = {c.max_ticks}", ""]
            path.write_text("\n".join(lines))
    except OSError as e:
        raise ConfigError(f"{path}: cannot write the calibration ({e.strerror})") from None
    return path


class SerialTickReader:
    """Raw present position of the head and arm servos of a connected serial robot, one sync read."""

    def __init__(self, robot, joints: tuple[str, ...] = JOINTS):
        self.bus = robot.bus
        self.ids = {n: robot.calibration[n].id for n in joints}
        self.address = ct.BY_NAME["present_position"].address

    def read_ticks(self) -> dict[str, int]:
        replies = self.bus.sync_read(self.ids.values(), self.address, 4)
        # As the backend's chain reads it: signed 4 bytes, no wrap applied.
        return {n: int.from_bytes(replies[i][0][:4], "little", signed=True) for n, i in self.ids.items()}


def previous_calibration(robot, warn: Callable[[str], None] = print) -> dict[str, ServoCalibration]:
    """The calibration the robot's config names, when that file can be read (for directions, and wheels)."""
    from backends.serial.robot import servo_calibration

    path = robot.config.calibration
    if path is None or not path.is_file():
        return {}
    try:
        return servo_calibration(robot.description, robot.config)
    except ConfigError as e:
        warn(f"warning: previous calibration not used: {e}")
        return {}


def default_output(robot, config_path: Path) -> Path:
    """Where the calibration goes: the file the config names, else ROBOTNAME-servos.json beside it."""
    if robot.config.calibration is not None:
        return robot.config.calibration
    return config_path.parent / f"{robot.description.name}-servos.json"


def calibrate(robot, operator: Operator, hints: Mapping[str, tuple[str, str]], joints: tuple[str, ...] = JOINTS,
              on_joint: Callable[[str], None] | None = None,
              progress: Callable[[str], None] = lambda line: None) -> ServoCalibrationResult:
    """Connect the robot (never enable it: torque stays off), record and fit ``joints``, close it
    again (torque off on any exit)."""
    previous = previous_calibration(robot, progress)
    specs = {**robot.description.head, **robot.description.arm}
    ids = {n: robot.config.servos[n].id for n in JOINTS}
    try:
        robot.connect()  # read only: torque off on every servo, never enabled here
        return calibrate_servos(SerialTickReader(robot), operator, ids, specs, hints, previous, joints,
                                on_joint=on_joint, progress=progress)
    finally:
        robot.close()  # torque off again, whatever happened


class ServoCalibrator:
    """The serial backend's servo-calibration tool, as ``SerialRobot.servo_calibrator()`` hands it out."""

    default_output = staticmethod(default_output)
    check_output = staticmethod(check_output)
    calibrate = staticmethod(calibrate)
    write_calibration = staticmethod(write_calibration)

    def scripted_operator(self, robot, answers_path: Path, joints: tuple[str, ...]) -> Operator:
        raise ConfigError(f"--answers {answers_path}: scripted answers move emulated servos; use --backend "
                          f"emulated, not {robot.backend}")
