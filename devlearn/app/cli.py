"""``devlearn``: the command line. Without a subcommand it plays the whole curriculum.

Subcommands live in ``devlearn/app/<name>.py`` (and ``calibration.cli``), each with
``add_arguments(parser)`` and ``run(args) -> int``, imported only when chosen (``command_module``).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from types import ModuleType

from threadpoolctl import threadpool_limits

from devlearn.errors import LearningError, UsageError
from robot_hal import ConfigError, HalError

# name -> one-line help
COMMANDS: dict[str, str] = {
    "run": "play the whole curriculum (the default when no command is given)",
    "check": "connect to a robot and run the HAL conformance checker",
    "evaluate": "play new games with a trained run's skills",
    "view": "open a run's Rerun recording in the viewer (or say how, without a display)",
    "doctor": "diagnose the servo bus and CAN nodes of a physical robot",
    "calibrate": "calibrate the stereo cameras or the servos",
    "experiment": "run a grid of runs on Ray and report them (mean +- std over runs)",
    "export": "write a run's tries as a dataset for robot-learning tools (LeRobot v2.1)",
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
        case "calibrate":
            from calibration import cli as module
        case "experiment":
            from devlearn.app import experiment as module
        case "export":
            from devlearn.app import export as module
        case _:
            raise KeyError(command)
    return module


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so every ``with robot:`` unwinds and disables torque."""


def _on_sigterm(signum, frame):  # noqa: ARG001
    raise Terminated()


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (exit 2) instead of usage + error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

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
