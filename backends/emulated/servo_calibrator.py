"""Servo calibration on the emulated robot: the serial backend's (``backends.serial.servo_calibration``),
plus an operator scripted from known answers, who moves the emulated servos by hand (torque off) to
the poses the prompts ask for: how the calibration is tested without a person."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path

from backends.serial.dynamixel.calibration import RAD_PER_TICK, TICKS_PER_REV, ServoCalibration
from backends.serial.servo_calibrator import JOINTS, ServoCalibrator
from robot_hal import ConfigError
from robot_hal.configfile import describe, read_toml


class ScriptedEmulatorOperator:
    """Scripted answers for the servo emulator: plays an operator who knows each joint's true calibration.

    ``truth`` maps joint -> ``ServoCalibration`` of how the joint is really mounted (zero ticks, sign),
    ``ranges`` joint -> (lower, upper) rad the joint can physically reach. With torque off the emulated
    servos are moved by setting their position directly, in steps, sampling after each, as a hand would.
    """

    def __init__(self, emulator, truth: Mapping[str, ServoCalibration],
                 ranges: Mapping[str, tuple[float, float]], steps: int = 24):
        self.emulator = emulator
        self.truth = dict(truth)
        self.ranges = dict(ranges)
        self.steps = steps
        self.phase: dict[str, int] = {}
        self.prompts: list[str] = []

    def _put(self, joint: str, radians: float) -> None:
        ticks = self.truth[joint].zero_ticks + self.truth[joint].sign * radians / RAD_PER_TICK
        with self.emulator.lock:
            servo = self.emulator.servo(self.truth[joint].id)
            if servo.torque_enabled:
                raise ConfigError(f"scripted operator: servo {servo.dxl_id} ({joint}) has torque on; "
                                  "it cannot be moved by hand")
            # Present position is reported modulo one turn, as a servo in position mode does.
            servo.position = float(round(ticks) % TICKS_PER_REV)
            servo.advance(self.emulator.clock())

    def _path(self, joint: str, start: float, end: float, sample: Callable[[], None]) -> None:
        for i in range(1, self.steps + 1):
            self._put(joint, start + (end - start) * i / self.steps)
            sample()

    def hold(self, joint: str, instruction: str) -> None:
        self.prompts.append(instruction)
        self._put(joint, 0.0)

    def move(self, joint: str, instruction: str, sample: Callable[[], None]) -> None:
        self.prompts.append(instruction)
        lower, upper = self.ranges[joint]
        phase = self.phase.get(joint, 0)
        self.phase[joint] = phase + 1
        if phase == 0:  # the positive move: a quarter of the way to the upper end
            self._path(joint, 0.0, 0.25 * upper, sample)
        else:  # the sweep: up to the upper end, down to the lower end, back to zero
            self._path(joint, 0.25 * upper, upper, sample)
            self._path(joint, upper, lower, sample)
            self._path(joint, lower, 0.0, sample)


ANSWER_KEYS = ("zero_ticks", "sign", "lower", "upper")


def _is_number(value: object) -> bool:
    # A bool is an int to Python, but true is no tick count.
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _answer(path: Path, name: str, entry: Mapping) -> dict:
    """One joint's answers, checked: ticks a whole number (int() would cut 2047.5 to 2047 unseen), sign
    +1 or -1, the range finite radians."""
    zero, sign = entry["zero_ticks"], entry["sign"]
    if not _is_number(zero) or zero != int(zero):
        raise ConfigError(f"{path}: {name}.zero_ticks: expected a whole number of ticks, got {describe(zero)}")
    if not _is_number(sign) or sign not in (1, -1):
        raise ConfigError(f"{path}: {name}.sign: expected +1 or -1, got {describe(sign)}")
    for key in ("lower", "upper"):
        if not _is_number(entry[key]):
            raise ConfigError(f"{path}: {name}.{key}: expected a finite number of radians, got "
                              f"{describe(entry[key])}")
    return {"zero_ticks": int(zero), "sign": int(sign), "lower": float(entry["lower"]),
            "upper": float(entry["upper"])}


def read_answers(path: Path) -> tuple[dict[str, dict], str]:
    """A scripted-answers file (JSON or TOML): joint -> {zero_ticks, sign, lower, upper} (rad) of the truth."""
    try:
        data = json.loads(path.read_text()) if path.suffix.lower() == ".json" else read_toml(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such answers file") from None
    except json.JSONDecodeError as e:
        raise ConfigError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: (top level): expected an object of joint -> answers, got {describe(data)}")
    unknown = sorted(set(data) - set(JOINTS))
    if unknown:
        raise ConfigError(f"{path}: {unknown[0]}: unknown joint (expected {', '.join(JOINTS)})")
    answers = {}
    for name, entry in data.items():
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{path}: {name}: expected an object of {', '.join(ANSWER_KEYS)}, got {describe(entry)}")
        missing = [k for k in ANSWER_KEYS if k not in entry]
        if missing:
            raise ConfigError(f"{path}: {name}.{missing[0]}: missing")
        answers[name] = _answer(path, name, entry)
    return answers, str(path)


def scripted_operator(robot, answers_path: Path, joints: tuple[str, ...]) -> ScriptedEmulatorOperator:
    """The scripted operator of an answers file (JSON/TOML: joint -> zero_ticks, sign, lower, upper)."""
    answers, source = read_answers(answers_path)
    missing = [n for n in joints if n not in answers]
    if missing:
        raise ConfigError(f"{source}: {missing[0]}: missing (every calibrated joint needs an answer)")
    truth = {n: ServoCalibration(n, robot.config.servos[n].id, int(a["sign"]), int(a["zero_ticks"]))
             for n, a in answers.items()}
    ranges = {n: (float(a["lower"]), float(a["upper"])) for n, a in answers.items()}
    return ScriptedEmulatorOperator(robot.emulator, truth, ranges)


class EmulatedServoCalibrator(ServoCalibrator):
    """The serial backend's tool, and an operator scripted from an answers file for the emulated servos."""

    def scripted_operator(self, robot, answers_path: Path, joints: tuple[str, ...]) -> ScriptedEmulatorOperator:
        return scripted_operator(robot, answers_path, joints)
