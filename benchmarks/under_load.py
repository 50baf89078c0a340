"""Run tests while CPU-bound processes compete for the cores: a busy host must make the emulated
robot slower, never different or failed.

Starts ``--hogs`` processes that spin (``while True: pass``), runs pytest on the given tests
``--runs`` times, stops the spinners (by their own pids) and prints one line per run.

    PYTHONPATH=. python benchmarks/under_load.py [--hogs 4] [--runs 1] [TESTS ...]

Default tests: the emulated robot's run-level tests and the doctor's. Exit code: 0 when every run passed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

DEFAULT_TESTS = ["tests/e2e/test_run_emulated.py", "tests/serial/test_doctor.py"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hogs", type=int, default=4, help="CPU-bound processes beside the tests (default: 4)")
    parser.add_argument("--runs", type=int, default=1, help="times the tests are run (default: 1)")
    parser.add_argument("tests", nargs="*", default=DEFAULT_TESTS)
    args = parser.parse_args()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    failed = 0
    try:
        time.sleep(1.0)  # let the spinners take the cores
        for k in range(1, args.runs + 1):
            t0 = time.monotonic()
            done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args.tests],
                                  capture_output=True, text=True)
            summary = (done.stdout.strip().splitlines() or ["(no output)"])[-1]
            load = os.getloadavg()[0]
            print(f"run {k}/{args.runs} beside {args.hogs} CPU-bound processes (load {load:.1f}): "
                  f"{'passed' if done.returncode == 0 else 'FAILED'} in {time.monotonic() - t0:.0f} s: {summary}",
                  flush=True)
            if done.returncode != 0:
                failed += 1
                print(done.stdout[-4000:], file=sys.stderr)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
