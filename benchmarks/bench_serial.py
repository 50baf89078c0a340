"""Control cycles per second of the serial backend against its emulator, beside what the wire allows.

A control cycle is what the learner does each step: read head and arm (one GroupSyncRead of present
current, velocity and position of 6 servos) and command both (one GroupSyncWrite of 6 goal positions),
inside ``robot.control_cycle()``. The emulator models the wire time at the configured 1 Mbit/s and
sleeps so replies arrive when real servos' would. "measured" runs it in the same process (one
thread, sharing the GIL with the driver); "own process" runs it as ``python -m backends.emulated``
(no GIL, but a process hop per packet on a 2-core machine); "CPU alone" skips the wire waits and
leaves the Python cost of driver and emulator. The exit code is 1 below 200 cycles/s.

Run: ``python -m benchmarks.bench_serial [--seconds 3] [--json out.json]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot, load_config
from backends.emulated.dynamixel import protocol as p
from backends.serial import SerialRobot
from benchmarks.results import publish, table

SERVOS = 6


def protocol_minimum(data_bytes: int, goal_bytes: int = 4, servos: int = SERVOS) -> int:
    """Bytes of one sync write of goals plus one sync read of ``data_bytes`` from ``servos`` servos.

    Sync write: header 4, id, length 2, instruction, address 2, size 2, CRC 2 (14 fixed bytes), then
    id + goal per servo. Sync read: the same 14 fixed bytes plus one id per servo; each servo answers
    with a status packet of header 4, id, length 2, instruction, error, data, CRC 2.
    """
    sync_write = 14 + servos * (1 + goal_bytes)
    sync_read = 14 + servos
    statuses = servos * (11 + data_bytes)
    return sync_write + sync_read + statuses


def run(seconds: float, sleep: bool = True) -> dict:
    """One measurement; ``sleep=False`` keeps the wire-time bookkeeping but not the waiting, which
    leaves the CPU cost of driver and emulator alone."""
    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    # Real time (no speed-up) and no rendering: the bus alone, as on the physical robot.
    emulator = dataclasses.replace(emulator, clock="wall", wire_time=True, sleep=sleep, time_scale=1.0, world="none")
    config = dataclasses.replace(config, cameras=dataclasses.replace(config.cameras, kind="static-test-double"))
    robot = EmulatedRobot(description, config, emulator)
    with robot:
        stats = robot.emulator.stats
        baud = robot.config.baud_rate
        cycles(robot, 0.1)  # warm up
        stats.reset()
        reads, writes = robot.chain.reads, robot.chain.writes
        retries = robot.counters.retries
        count, elapsed = cycles(robot, seconds)
        robot.bus.packets.ping(robot.bus.port, 1)  # let the last sync write be counted
        on_wire = stats.bytes_from_host + stats.bytes_to_host - (10 + 14)  # less the ping and its status
        wire_s = stats.wire_time_s - p.wire_seconds(24, baud)
        result = {
            "baud_rate": baud,
            "cycles": count,
            "seconds": round(elapsed, 3),
            "cycles_per_s": round(count / elapsed, 1),
            "wire_time_per_cycle_ms": round(1e3 * wire_s / count, 3),
            "wire_limited_cycles_per_s": round(count / wire_s, 1),
            "sync_reads_per_cycle": round((robot.chain.reads - reads) / count, 3),
            "sync_writes_per_cycle": round((robot.chain.writes - writes) / count, 3),
            "bytes_per_cycle": round(on_wire / count, 1),
            "protocol_minimum_bytes": protocol_minimum(4),
            "protocol_minimum_bytes_with_current": protocol_minimum(10),
            "retries": robot.counters.retries - retries,
        }
    return result


def cycles(robot: SerialRobot, seconds: float) -> tuple[int, float]:
    """Control cycles for ``seconds``: read head and arm, command both, one sync read + one sync write.
    Returns (cycles, elapsed seconds)."""
    homes = {n: s.home for n, s in robot.limits.items()}
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        phase = 0.05 * math.sin(count * 0.05)
        with robot.control_cycle():
            robot.head.command({n: homes[n] + phase for n in robot.head.names})
            robot.arm.command({n: homes[n] + (phase if n != "gripper" else 0.0) for n in robot.arm.names})
        count += 1
    return count, time.perf_counter() - start


def run_out_of_process(seconds: float) -> float:
    """Cycles/s with the emulator in its own process: the driver no longer shares the GIL with it,
    as with a real bus (where the servos are not Python at all)."""
    import tempfile

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}

    proc = subprocess.Popen(
        [sys.executable, "-m", "backends.emulated"],
        cwd=root,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        port = proc.stdout.readline().split()[1]
        # The real robot's factory on the emulator's servos: config/emulated.toml read as a robot.toml.
        with tempfile.TemporaryDirectory(prefix="bench-serial-") as tmp:
            real = Path(tmp) / "robot.toml"
            real.write_text(DEFAULT_CONFIG.read_text().replace('backend = "emulated"', 'backend = "serial"'))
            with SerialRobot.from_config(real, port=port) as robot:
                cycles(robot, 0.2)  # warm up
                count, elapsed = cycles(robot, seconds)
                return count / elapsed
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = parser.parse_args()
    r = run(args.seconds)
    r["cpu_only_cycles_per_s"] = run(args.seconds / 2, sleep=False)["cycles_per_s"]
    r["out_of_process_cycles_per_s"] = round(run_out_of_process(args.seconds), 1)
    rows = [
        ("measured (target >= 200)", f"{r['cycles_per_s']:.1f}"),
        (f"wire time alone ({r['wire_time_per_cycle_ms']} ms a cycle)", f"{r['wire_limited_cycles_per_s']:.1f}"),
        ("emulator in a second process", f"{r['out_of_process_cycles_per_s']:.1f}"),
        ("CPU alone (driver + emulator, no wire waits)", f"{r['cpu_only_cycles_per_s']:.1f}"),
    ]
    body = "\n\n".join([
        f"The serial driver against the servo emulator at {r['baud_rate'] / 1e6:g} Mbit/s, {SERVOS} servos, "
        f"{r['cycles']} cycles of one sync write and one sync read; the wire time is modelled.",
        table(("cycles/s", "value"), rows),
        f"Per cycle: {r['sync_reads_per_cycle']} sync read, {r['sync_writes_per_cycle']} sync write, "
        f"{r['bytes_per_cycle']} bytes on the wire; protocol minimum {r['protocol_minimum_bytes']} bytes "
        f"(positions only), {r['protocol_minimum_bytes_with_current']} bytes (current, velocity and position, "
        f"the block read here). Retries: {r['retries']}."])
    print(body)
    publish("serial-bus", "Servo bus against the emulator", body)
    if args.json:
        args.json.write_text(json.dumps(r, indent=2) + "\n")
    return 0 if r["cycles_per_s"] >= 200 else 1


if __name__ == "__main__":
    sys.exit(main())
