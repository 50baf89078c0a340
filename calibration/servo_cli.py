"""``devlearn calibrate servos``: record each joint's zero, direction and range on the serial robot.

The robot is connected, never enabled: every servo has torque off from the first packet to the last
(``Robot.close`` in a ``finally`` turns it off again on any exit: Enter, Ctrl-C, an error). A person
answers the prompts on the terminal; ``--answers FILE`` replaces the person by a script that, on the
emulator (``port = "emulator"``), moves the emulated servos to the poses the prompts ask for.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from robot_hal import ARM_JOINTS, HEAD_JOINTS, ConfigError

# The joints calibrated, head first (as calibration.servos.JOINTS; not imported, so that parsing the
# command line does not load the serial backend).
JOINTS = HEAD_JOINTS + ARM_JOINTS

SAMPLE_PERIOD_S = 0.02


def add_servos(targets) -> None:
    p = targets.add_parser("servos", help="record each servo's zero offset, direction and range (torque off)",
                           description="With torque off, put each joint in its zero pose, move it in its "
                                       "positive direction, then through its whole range; writes the "
                                       "calibration file the serial backend reads ([serial] calibration).")
    p.add_argument("--backend", default="serial", choices=("serial", "sim"),
                   help="only serial: the simulator's joints need no calibration")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="serial robot TOML (default: config/emulated.toml)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="calibration file to write, .json or .toml (default: the config's [serial] "
                        "calibration, else ROBOTNAME-servos.json beside the config)")
    p.add_argument("--answers", type=Path, default=None, metavar="FILE",
                   help="emulator only: scripted answers (JSON/TOML: joint -> zero_ticks, sign, lower, upper) "
                        "instead of prompts")
    p.add_argument("--joints", default=",".join(JOINTS), metavar="LIST",
                   help="comma-separated joints to calibrate (default: all six); the others are kept")
    p.set_defaults(func=run_servos)


class TerminalOperator:
    """A person at the terminal: each step is a prompt answered with Enter; moves are sampled meanwhile."""

    def __init__(self, read_line: Callable[[str], str] = input, period_s: float = SAMPLE_PERIOD_S):
        self.read_line = read_line
        self.period_s = period_s

    def _ask(self, text: str) -> None:
        try:
            self.read_line(f"{text}, then press Enter ")
        except EOFError:
            raise ConfigError("servo calibration: no answer on stdin (end of input); run it on a terminal, "
                              "or give --answers FILE on the emulator") from None

    def hold(self, joint: str, instruction: str) -> None:
        self._ask(instruction)

    def move(self, joint: str, instruction: str, sample: Callable[[], None]) -> None:
        # The prompt waits in a helper thread; the bus stays on this thread, sampling until Enter.
        done = threading.Event()
        failure: list[BaseException] = []

        def wait() -> None:
            try:
                self._ask(instruction)
            except BaseException as e:  # noqa: BLE001 - handed to the sampling thread below
                failure.append(e)
            finally:
                done.set()

        threading.Thread(target=wait, name="calibrate-prompt", daemon=True).start()
        while not done.wait(self.period_s):
            sample()
        if failure:
            raise failure[0]


class SerialTickReader:
    """Raw present position of the head and arm servos, one sync read for all six."""

    def __init__(self, robot, joints: tuple[str, ...] = JOINTS):
        from backends.dxl_emulator import control_table as ct

        self.bus = robot.bus
        self.ids = {n: robot.calibration[n].id for n in joints}
        self.address = ct.BY_NAME["present_position"].address

    def read_ticks(self) -> dict[str, int]:
        replies = self.bus.sync_read(self.ids.values(), self.address, 4)
        # As the backend's chain reads it: signed 4 bytes, no wrap applied.
        return {n: int.from_bytes(replies[i][0][:4], "little", signed=True) for n, i in self.ids.items()}


def _joints(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in JOINTS]
    if unknown or not names:
        raise ConfigError(f"--joints {text!r}: expected some of {', '.join(JOINTS)}")
    return tuple(n for n in JOINTS if n in names)


def _previous(config, description) -> dict:
    """The calibration the config already names, if it can be read (for directions, and wheel entries)."""
    from backends.serial.robot import servo_calibration

    if config.calibration is None or not config.calibration.is_file():
        return {}
    try:
        return servo_calibration(description, config)
    except ConfigError as e:
        print(f"warning: previous calibration not used: {e}")
        return {}


def _default_out(config_path: Path, config, description) -> Path:
    if config.calibration is not None:
        return config.calibration
    return config_path.parent / f"{description.name}-servos.json"


def run_servos(args: argparse.Namespace) -> int:
    if args.backend != "serial":
        raise ConfigError(f"calibrate servos: --backend {args.backend} has no servos to calibrate; "
                          "use --backend serial")
    import dataclasses

    from backends.serial import SerialRobot, load_config
    from backends.serial.calibration import ServoCalibration

    from .servos import ScriptedEmulatorOperator, calibrate_servos, read_answers, write_calibration

    joints = _joints(args.joints)
    path = Path(args.config) if args.config is not None else SerialRobot.default_config
    description, config, data = load_config(path)
    previous = _previous(config, description)
    out = args.out or _default_out(path, config, description)
    answers = None
    if args.answers is not None:
        if not config.emulated:
            raise ConfigError(f"--answers {args.answers}: scripted answers move emulated servos; {path} has "
                              f'[serial] port = "{config.port}", not "emulator"')
        answers, source = read_answers(args.answers)
        missing = [n for n in joints if n not in answers]
        if missing:
            raise ConfigError(f"{source}: {missing[0]}: missing (every calibrated joint needs an answer)")
    # Ticks are read raw, so the old file cannot colour the new one; it is kept for the connect only
    # (which writes the servos' position limits), so a run that stops early leaves those as they were.
    session = config if previous else dataclasses.replace(config, calibration=None)
    robot = SerialRobot(description, session, can_table=data.get("can"), source=str(path))
    if answers is not None:
        truth = {n: ServoCalibration(n, config.servos[n].id, int(a["sign"]), int(a["zero_ticks"]))
                 for n, a in answers.items()}
        ranges = {n: (float(a["lower"]), float(a["upper"])) for n, a in answers.items()}
        operator = ScriptedEmulatorOperator(robot.emulator, truth, ranges)
    else:
        operator = TerminalOperator()
    specs = {**description.head, **description.arm}
    ids = {n: config.servos[n].id for n in JOINTS}
    print(f"servo calibration of {description.name} on {config.port}: torque is off on every servo; "
          "hold the arm, it may sag")
    try:
        robot.connect()  # read only: torque off on every servo, never enabled here
        result = calibrate_servos(SerialTickReader(robot), operator, ids, specs, previous, joints,
                                  on_joint=lambda n: print(f"-- {n} (servo {ids[n]})"), progress=print)
    finally:
        robot.close()  # torque off again, whatever happened
    for line in result.summary():
        print(line)
    for warning in result.warnings:
        print(f"warning: {warning}")
    written = write_calibration(out, result.calibrations)
    print(f"wrote {written}")
    if config.calibration is None or config.calibration.resolve() != written.resolve():
        try:
            relative = written.resolve().relative_to(path.resolve().parent)
        except ValueError:
            relative = written.resolve()
        print(f'to use it, set calibration = "{relative}" in the [serial] table of {path}')
    sys.stdout.flush()
    return 0
