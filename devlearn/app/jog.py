"""``devlearn jog``: move one joint, or the wheels, in small steps from the keyboard, to check each
joint's direction, zero and limits before a run.

Every step goes through the HAL: a joint's goal is clamped to its limits and its max step (the
result's clamps are printed), the wheels turn by ``drive`` increments (max step, max velocity, stopped
at the end, so the deadman never has to). Keys are read one at a time from a stream: a terminal in
cbreak mode (no Enter needed), or any text stream, so a script drives it too. ``with robot:``
turns torque off on every exit: q, the end of the input, Ctrl-C, an error.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Iterator
from typing import TextIO

from devlearn.app.options import add_robot_arguments, robot_options
from robot_hal import Robot, create_robot

STEPS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5)  # rad (the wheels: rad of wheel rotation)
DEFAULT_STEP = 2
WHEELS = "wheels"  # both wheels together: the robot drives straight

HELP = ("keys: 1-9 choose (joints in the order listed, 9 both wheels), n/p next/previous, + or = step up, - step "
        "down, [ ] smaller/larger step, z to the calibrated zero (0 rad), h to the home pose, ? this help, q quit")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robot_arguments(parser)
    parser.epilog = HELP
    parser.set_defaults(func=run)


@contextlib.contextmanager
def keys_from(stream: TextIO) -> Iterator[Iterator[str]]:
    """The keys of ``stream`` one by one: a terminal without line buffering or echo (restored after),
    anything else as its characters come."""
    if not stream.isatty():
        yield iter(lambda: stream.read(1), "")
        return
    import termios
    import tty

    fd = stream.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    try:
        yield iter(lambda: os.read(fd, 1).decode(errors="replace"), "")
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class Jog:
    """The jog session on an enabled robot: one chosen joint (or the wheels), one step size."""

    def __init__(self, robot: Robot, say: Callable[[str], None] = print):
        self.robot = robot
        self.say = say
        self.groups = {**{n: robot.head for n in robot.head.names}, **{n: robot.arm for n in robot.arm.names}}
        self.choices = (*self.groups, *robot.base.names, WHEELS)
        self.joint = self.choices[0]
        self.step = STEPS[DEFAULT_STEP]

    # -- readings -----------------------------------------------------------------------------
    def reading(self, joint: str) -> float:
        if joint in self.groups:
            return self.groups[joint].read()[joint]
        odometry = self.robot.base.odometry().positions
        return odometry["m1"] if joint == WHEELS else odometry[joint]

    def status(self, joint: str) -> str:
        if joint == WHEELS:
            odo = self.robot.base.odometry().positions
            return f"{WHEELS:<8} m1 {odo['m1']:+.3f} rad  m2 {odo['m2']:+.3f} rad (turned so far)  step {self.step:g}"
        spec = self.robot.limits[joint]
        if joint in self.groups:
            return (f"{joint:<8} {self.reading(joint):+.3f} rad from the calibrated zero  home {spec.home:+.3f}  "
                    f"limits [{spec.lower:+.3f}, {spec.upper:+.3f}]  max step {spec.max_step:g}  step {self.step:g}")
        return (f"{joint:<8} {self.reading(joint):+.3f} rad (turned so far)  max step {spec.max_step:g}  "
                f"step {self.step:g}")

    def overview(self) -> None:
        for i, joint in enumerate(self.choices, 1):
            self.say(f"{i}: {self.status(joint)}")

    # -- actions ------------------------------------------------------------------------------
    def go(self, joint: str, target: float) -> None:
        """Send ``joint`` toward ``target`` through the HAL, wait until it is there, say what happened."""
        group = self.groups[joint]
        sent = group.command({joint: target})
        group.move(sent.sent, timeout=2.0)
        self._report(sent.clamps)

    def turn(self, delta: float) -> None:
        wheels = ("m1", "m2") if self.joint == WHEELS else (self.joint,)
        done = self.robot.base.drive({w: delta for w in wheels}, timeout=5.0)
        self._report(done.command.clamps)

    def _report(self, clamps) -> None:
        line = self.status(self.joint)
        for c in clamps:
            line += f"  CLAMPED ({c.reason}): asked {c.requested:+.3f}, sent {c.sent:+.3f}"
        self.say(line)

    def press(self, key: str) -> bool:
        """Act on one key; False once it was q."""
        if key == "q":
            return False
        if key.isdigit() and 1 <= int(key) <= len(self.choices):
            self.joint = self.choices[int(key) - 1]
            self.say(self.status(self.joint))
        elif key in "np":
            i = self.choices.index(self.joint) + (1 if key == "n" else -1)
            self.joint = self.choices[i % len(self.choices)]
            self.say(self.status(self.joint))
        elif key in "[]":
            i = STEPS.index(self.step) + (1 if key == "]" else -1)
            self.step = STEPS[max(0, min(len(STEPS) - 1, i))]
            self.say(f"step {self.step:g} rad")
        elif key in "+=-":
            delta = self.step if key != "-" else -self.step
            if self.joint in self.groups:
                self.go(self.joint, self.reading(self.joint) + delta)
            else:
                self.turn(delta)
        elif key in "zh":
            if self.joint not in self.groups:
                self.say("the wheels have no zero or home pose: they turn freely")
            else:
                self.go(self.joint, 0.0 if key == "z" else self.robot.limits[self.joint].home)
        elif key == "?":
            self.say(HELP)
        # Anything else (Enter, a space, an arrow key's bytes) is ignored.
        return True


def jog(robot: Robot, keys: Iterator[str], say: Callable[[str], None] = print) -> None:
    """Run the session on an enabled robot until q or the end of the keys."""
    session = Jog(robot, say)
    say(HELP)
    session.overview()
    for key in keys:
        if not session.press(key):
            break


def run(args: argparse.Namespace) -> int:
    robot = create_robot(args.backend, args.config, seed=args.seed, **robot_options(args))
    with robot, keys_from(sys.stdin) as keys:  # torque off on every way out
        jog(robot, keys, lambda line: print(line, flush=True))
    print("torque off; bye")
    return 0
