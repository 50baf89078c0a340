"""``devlearn``: the command line. Without a subcommand it plays the whole curriculum.

Subcommands live in ``devlearn/app/<name>.py`` (and ``calibration.cli``), each with
``add_arguments(parser)`` and ``run(args) -> int``, imported only when chosen (``command_module``).
"""

from __future__ import annotations

import argparse
import difflib
import logging
import math
import os
import re
import signal
import sys
from types import ModuleType

from threadpoolctl import threadpool_limits

from devlearn.errors import LearningError, UsageError
from devlearn.runs.provenance import provenance
from robot_hal import ConfigError, HalError

# name -> one-line help
COMMANDS: dict[str, str] = {
    "run": "play the whole curriculum (the default when no command is given)",
    "check": "connect to a robot and run the HAL conformance checker",
    "evaluate": "play new games with a trained run's skills",
    "view": "open a run's Rerun recording in the viewer (or say how, without a display)",
    "doctor": "diagnose the servo bus and CAN nodes of a physical robot",
    "find-port": "find which serial port is the servo bus adapter (unplug it and see which vanished)",
    "setup-motors": "give new servos their ids and the bus baud rate, one servo at a time",
    "find-cameras": "list the cameras OpenCV can open, save a frame of each, print their [serial.cameras] lines",
    "jog": "move one joint or the wheels in small steps from the keyboard (limits, zero, direction)",
    "calibrate": "calibrate the stereo cameras or the servos",
    "experiment": "run a grid of runs on Ray and report them (mean +- std over runs)",
    "export": "write a run's tries as a dataset for robot-learning tools (LeRobot v2.1)",
    "replay": "learn again from a finished run's samples, with its profile or other learner keys (no robot)",
}


def command_module(command: str) -> ModuleType:
    """The module of one command, imported only now: each pulls in what it alone needs."""
    match command:
        case "run":
            from devlearn.app import run as module
        case "check":
            from devlearn.app import check as module
        case "evaluate":
            from devlearn.app import evaluate as module
        case "view":
            from devlearn.app import view as module
        case "doctor":
            from devlearn.app import doctor as module
        case "find-port":
            from devlearn.app import find_port as module
        case "setup-motors":
            from devlearn.app import setup_motors as module
        case "find-cameras":
            from devlearn.app import find_cameras as module
        case "jog":
            from devlearn.app import jog as module
        case "calibrate":
            from calibration import cli as module
        case "experiment":
            from devlearn.app import experiment as module
        case "export":
            from devlearn.app import export as module
        case "replay":
            from devlearn.app import replay as module
        case _:
            raise KeyError(command)
    return module


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so every ``with robot:`` unwinds and disables torque."""


def _on_sigterm(signum, frame):  # noqa: ARG001
    raise Terminated()


class _Version(argparse.Action):
    """``--version``: the version and, in a checkout, the commit (asked of git only when wanted)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print the version and commit, then exit")

    def __call__(self, parser, namespace, values, option_string=None):
        p = provenance()
        print(f"devlearn {p['version']}" + (f" (commit {p['commit']})" if p["commit"] else ""))
        parser.exit(0)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (exit 2) instead of usage + error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}{self._did_you_mean(message)} (see {self.prog} --help)\n")

    def _did_you_mean(self, message: str) -> str:
        """For a mistyped option, the closest one this command has."""
        unknown = re.match(r"unrecognized arguments: (.*)", message)
        if unknown is None:
            return ""
        options = [o for action in self._actions for o in action.option_strings]
        for word in unknown.group(1).split():
            close = difflib.get_close_matches(word.split("=")[0], options, n=1, cutoff=0.6) if word[:1] == "-" else []
            if close:
                return f" (did you mean {close[0]}?)"
        return ""

    def _get_value(self, action, arg_string):
        # Every number option of every command: finite, and a seed is one numpy accepts.
        value = super()._get_value(action, arg_string)
        if action.type is float and not math.isfinite(value):
            raise argparse.ArgumentError(action, f"expected a finite number, got {arg_string!r}")
        if action.type is int and action.dest == "seed" and not 0 <= value < 2 ** 32:
            raise argparse.ArgumentError(action, f"expected a seed in 0..{2 ** 32 - 1}, got {arg_string}")
        return value


def build_parser(command: str) -> argparse.ArgumentParser:
    help_text = COMMANDS[command]
    prog = "devlearn" if command == "run" else f"devlearn {command}"
    epilog = "commands:\n" + "\n".join(f"  {n:<10} {h}" for n, h in COMMANDS.items()) if command == "run" else None
    parser = _Parser(prog=prog, description=help_text, epilog=epilog,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    if command == "run":
        parser.add_argument("--version", action=_Version)
    command_module(command).add_arguments(parser)
    return parser


def one_compute_thread() -> None:
    """One BLAS thread and one OpenCV thread in this process and its children.

    BLAS: the learner's matrices are small, and the thread count changes the order of floating-point
    sums, which conjugate gradient amplifies: with this machine's two threads, default seed 0 ended
    at R1 0.012966 alone and 0.012984 inside Ray, whose workers have OMP_NUM_THREADS=1.
    OpenCV: the images are 160x120, too small to split; a quick run on two OpenCV threads took
    1.02x the wall time of the same run on one beside it."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM"):
        os.environ[var] = "1"  # libraries loaded from now on (OpenCV reads its own variable), and children
    threadpool_limits(1)  # those loaded already (numpy's)
    # An OpenCV loaded already has read its variable. It is not imported here: 0.12 s that the
    # commands without images would pay.
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(1)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    one_compute_thread()
    if argv and argv[0][:1] != "-" and argv[0] not in COMMANDS:  # `devlearn` itself takes no positional
        close = difflib.get_close_matches(argv[0], COMMANDS, n=1, cutoff=0.5)
        hint = f"did you mean {close[0]}?" if close else f"commands: {', '.join(COMMANDS)}"
        print(f"devlearn: error: unknown command {argv[0]!r} ({hint})", file=sys.stderr)
        return 2
    command = argv.pop(0) if argv and argv[0] in COMMANDS else "run"
    parser = build_parser(command)
    args = parser.parse_args(argv)  # exits 2 with a one-line usage error on bad options
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, UsageError) as e:
        print(f"devlearn: error: {e}", file=sys.stderr)
        return 2
    except UnicodeDecodeError as e:  # a reader that is not configfile's met a non-UTF-8 file
        print(f"devlearn: error: a file is not UTF-8 text ({e.reason} at byte {e.start})", file=sys.stderr)
        return 2
    except RecursionError:
        print("devlearn: error: an input file nests too deeply to read", file=sys.stderr)
        return 2
    except (LearningError, FloatingPointError) as e:  # FloatingPointError: an RBF network diverged
        print(f"devlearn: learning stopped: {e}", file=sys.stderr)
        return 1
    except HalError as e:
        print(f"devlearn: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("devlearn: interrupted; robot stopped and disabled, finished stages are checkpointed", file=sys.stderr)
        return 130
    except Terminated:
        print("devlearn: terminated; robot stopped and disabled, finished stages are checkpointed", file=sys.stderr)
        return 143
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
