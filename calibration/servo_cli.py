"""``devlearn calibrate servos``: record each joint's zero, direction and range on the serial robot.

The robot is built through ``robot_hal.create_robot`` and connected, never enabled: every servo has
torque off from the first packet to the last (``Robot.close`` in a ``finally`` turns it off again on
any exit: Enter, Ctrl-C, an error). The ticks and the file are the backend's
(``robot_class(backend).servo_calibrator()``); this module is the conversation. A person
answers the prompts on the terminal; ``--answers FILE`` replaces the person by a script that, on the
emulated robot (``--backend emulated``), moves the emulated servos to the poses the prompts ask for.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from robot_hal import ARM_JOINTS, HEAD_JOINTS, ConfigError, create_robot, robot_class

# The joints calibrated, head first.
JOINTS = HEAD_JOINTS + ARM_JOINTS

# What zero and positive mean for each joint: the conventions of the robot description and the sim.
HINTS = {
    "pan": ("head looking straight ahead", "turn the head to the left (counter-clockwise seen from above)"),
    "tilt": ("head looking level, at the horizon", "tilt the head up"),
    "shoulder": ("arm pointing straight ahead", "swing the arm to the left (counter-clockwise from above)"),
    "elbow": ("upper arm horizontal", "pitch the upper arm down, toward the floor"),
    "wrist": ("hand in line with the upper arm", "fold the hand down"),
    "gripper": ("fingers fully closed", "open the fingers"),
}

SAMPLE_PERIOD_S = 0.02


def add_servos(targets) -> None:
    p = targets.add_parser("servos", help="record each servo's zero offset, direction and range (torque off)",
                           description="With torque off, put each joint in its zero pose, move it in its "
                                       "positive direction, then through its whole range; writes the "
                                       "calibration file the serial backend reads ([serial] calibration).")
    p.add_argument("--backend", default="serial", choices=("serial", "emulated", "sim"),
                   help="serial (the real robot, with --config) or emulated; the simulator's joints need none")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="robot TOML (the real robot's; default for --backend emulated: config/emulated.toml)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="calibration file to write, .json or .toml (default: the config's [serial] "
                        "calibration, else ROBOTNAME-servos.json beside the config)")
    p.add_argument("--answers", type=Path, default=None, metavar="FILE",
                   help="--backend emulated only: scripted answers (JSON/TOML: joint -> zero_ticks, sign, "
                        "lower, upper) instead of prompts")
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
                              "or give --answers FILE with --backend emulated") from None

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


def _joints(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in JOINTS]
    if unknown or not names:
        raise ConfigError(f"--joints {text!r}: expected some of {', '.join(JOINTS)}")
    return tuple(n for n in JOINTS if n in names)


def _refuse_the_config(out: Path, config: Path) -> None:
    # resolve() follows symlinks and tidies ./ and ..; samefile also catches a hard link.
    same = out.resolve() == config.resolve() or (out.exists() and config.exists() and out.samefile(config))
    if same:
        raise ConfigError(f"{out}: is the robot config {config}; the calibration goes in a file of its own "
                          "(--out FILE)")


def run_servos(args: argparse.Namespace) -> int:
    api = robot_class(args.backend).servo_calibrator()  # refuses a backend without servos
    joints = _joints(args.joints)
    if args.answers is not None and args.backend != "emulated":
        raise ConfigError(f"--answers {args.answers}: scripted answers move emulated servos; use --backend "
                          f"emulated, not {args.backend}")
    path = Path(args.config) if args.config is not None else robot_class(args.backend).default_config
    # Ticks are read raw; a calibration file the config names but that is missing or unreadable is
    # replaced by the defaults for the session (the connect writes the servos' position limits with it).
    robot = create_robot(args.backend, path, calibrating=True)
    out = args.out or api.default_output(robot, path)
    _refuse_the_config(out, path)
    api.check_output(out, robot.config.servos)
    operator = (api.scripted_operator(robot, args.answers, joints) if args.answers is not None
                else TerminalOperator())
    print(f"servo calibration of {robot.name} on {robot.bus.port_name or 'the emulated bus'}: torque is off on "
          "every servo; hold the arm, it may sag")
    result = api.calibrate(robot, operator, HINTS, joints,
                           on_joint=lambda n: print(f"-- {n} (servo {robot.config.servos[n].id})"), progress=print)
    for line in result.summary():
        print(line)
    for warning in result.warnings:
        print(f"warning: {warning}")
    written = api.write_calibration(out, result.calibrations)
    print(f"wrote {written}")
    named = robot.config.calibration
    if named is None or named.resolve() != written.resolve():
        try:
            relative = written.resolve().relative_to(path.resolve().parent)
        except ValueError:
            relative = written.resolve()
        print(f'to use it, set calibration = "{relative}" in the [serial] table of {path}')
    sys.stdout.flush()
    return 0
