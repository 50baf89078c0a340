"""A noisy bus: the whole curriculum on the emulated robot (the real serial driver against the
Dynamixel emulator and the digital twin) with 1 % of the servos' status packets corrupted and 0.1 %
of the bytes on the wire dropped, to the end.

    python -m benchmarks.bench_bus_noise [--profile quick] [--seed 0] [--corrupt 0.01] [--drop 0.001]

Checks what the robustness issue asks of it: exit 0, every stage saturated, the retries counted in
the report, and after exit every servo with torque off and both wheels at zero (read from the
emulator's final state, written after the backend's torque-off). Publishes
docs/results/bus-noise-PROFILE.md (stamped); ``--profile default`` is the soak, and with
``--corrupt 0 --drop 0`` the same run on a quiet bus (bus-noise-PROFILE-quiet.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from backends.emulated import DEFAULT_CONFIG
from backends.emulated.config import write_variant
from benchmarks.results import publish, table

WHEEL_IDS = ("7", "8")


def unsafe_servos(final: dict) -> list[str]:
    """Servos left with torque on, and wheels left turning or commanded to turn."""
    bad = [f"servo {i}: torque on" for i, s in final.items() if s["torque_enable"]]
    bad += [f"wheel {i}: goal {final[i]['goal_velocity']}, turning {final[i]['present_velocity']}"
            for i in WHEEL_IDS if final[i]["goal_velocity"] or final[i]["present_velocity"]]
    return bad


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--corrupt", type=float, default=0.01, help="fraction of status packets corrupted")
    parser.add_argument("--drop", type=float, default=0.001, help="fraction of bytes dropped")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-bus-noise-") as tmp:
        folder = Path(tmp)
        config, final_path = write_variant(folder, DEFAULT_CONFIG, corrupt_packet_rate=str(args.corrupt),
                                           drop_byte_rate=str(args.drop))
        run = folder / "run"
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "devlearn", "--backend", "emulated", "--config", str(config),
                               "--profile", args.profile, "--seed", str(args.seed), "--out", str(run),
                               "--rerun", "off"], capture_output=True, text=True)
        wall = time.monotonic() - t0
        if done.returncode != 0:
            raise SystemExit(f"the noisy emulated run failed (exit {done.returncode}): {done.stderr.strip()[-600:]}")
        report = json.loads((run / "report.json").read_text())
        final = json.loads(final_path.read_text())
    devices, safety = report["devices"], report["safety"]
    bus, emulator = devices["bus"], devices["emulator"]
    stages = [(s["constraint"], "yes" if s["saturated"] else "**no**", s["epochs"], s["samples"])
              for s in report["stages"]]
    unsafe = unsafe_servos(final)
    ev = report["evaluation"]
    packets = emulator["status_packets"]
    counters = [("status packets (emulator)", packets), ("retries (driver)", bus["retries"]),
                ("retries per 100 status packets", f"{100 * bus['retries'] / max(packets, 1):.2f}"),
                ("retries in report.safety", safety["retries"]), ("servos lost", len(bus["lost_servos"])),
                *((f"emulator: {k.replace('_', ' ')}", v) for k, v in sorted(emulator.items())
                  if k != "status_packets" and isinstance(v, int | float))]
    all_saturated = all(s["saturated"] for s in report["stages"])
    verdict = ("every stage saturated, " if all_saturated else "**not every stage saturated**, ") + \
              ("every servo torque off and both wheels at zero after exit" if not unsafe else
               "**left unsafe: " + "; ".join(unsafe) + "**")
    body = (f"`devlearn --backend emulated --profile {args.profile} --seed {args.seed}` with "
            f"`corrupt_packet_rate = {args.corrupt:g}` and `drop_byte_rate = {args.drop:g}` in `[emulator.faults]` "
            f"of config/emulated.toml: {verdict}. Wall {wall:.0f} s on this machine, "
            f"{report['cpu_s']:.0f} CPU s in the run's process.\n\n"
            + table(["stage", "saturated", "epochs", "samples"], stages) + "\n\n"
            + table(["counter", "value"], counters) + "\n\n"
            + table(["network", "test error"], [(k, f"{v['test_error']:.4f}") for k, v in report["networks"].items()])
            + "\n\n" + table(["game", "success"], [(k, f"{v['successes']}/{v['trials']}") for k, v in ev.items()]))
    quiet = not args.corrupt and not args.drop  # the same run without noise, to compare with
    publish(f"bus-noise-{args.profile}{'-quiet' if quiet else ''}",
            f"A {'quiet' if quiet else 'noisy'} bus ({args.profile} profile, emulated robot)", body)
    print(body)
    return 0 if all_saturated and not unsafe else 1


if __name__ == "__main__":
    sys.exit(main())
