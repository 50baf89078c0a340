"""Serve an emulated servo chain on a pty from its own process, for other programs to open.

    python -m backends.emulated [--config config/emulated.toml] [--no-sleep]

prints ``port /dev/pts/N`` and serves until SIGINT or SIGTERM; then point anything at that port,
e.g. ``devlearn doctor --backend emulated --port /dev/pts/N`` or
``SerialRobot.from_config(path, port=...)``. The servos
(ids, models, baud rate) are those of the robot config's ``[serial]`` table.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from devlearn_config import shipped


def main(argv: list[str] | None = None) -> int:
    default = shipped("emulated.toml")
    parser = argparse.ArgumentParser(
        prog="python -m backends.emulated", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--config", type=Path, default=default, help="robot TOML whose [serial] servos to emulate"
    )
    parser.add_argument("--no-sleep", action="store_true", help="model wire time but do not wait for it")
    parser.add_argument("--seed", type=int, default=0, help="seed of the injected faults")
    args = parser.parse_args(argv)
    # The config format is the emulated robot's.
    from backends.emulated import emulated_bus, load_config
    from backends.emulated.clock import ScaledClock
    from backends.serial import servo_calibration

    loaded = load_config(args.config)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    calibration = servo_calibration(description, config)
    # Wall time, whatever the config's time_scale: the programs that open this port (doctor, a
    # SerialRobot given port=...) run on the wall clock.
    emu = emulated_bus(description, config, emulator, calibration, seed=args.seed, sleep=not args.no_sleep,
                       clock=ScaledClock(1.0))
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with emu:
        print(f"port {emu.port}", flush=True)
        ids = ", ".join(str(s.dxl_id) for s in emu.chain)
        print(f"serving servos {ids} ({args.config}); Ctrl-C to stop", file=sys.stderr, flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
