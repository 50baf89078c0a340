"""``devlearn export RUN --format lerobot --out DIR``: a run's tries as a dataset for robot-learning
tools (docs/export.md). Read from the run's recording; written into a fresh folder, which appears
whole or not at all."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from devlearn.errors import UsageError
from devlearn.runs.folder import read_run_config, require_new_folder

FORMATS = ("lerobot",)
RECORDING = "recording.rrd"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", type=Path, metavar="RUN", help="a run folder")
    parser.add_argument("--format", choices=FORMATS, required=True,
                        help="lerobot: the LeRobot dataset layout, format v2.1")
    parser.add_argument("--out", type=Path, required=True, help="the dataset folder to write (new, or empty)")
    parser.set_defaults(func=run)


def check_out(out: Path) -> None:
    require_new_folder(out, "export --out")
    if not out.parent.is_dir():
        raise UsageError(f"export --out {out}: no folder {out.parent} to write it in")


def run(args: argparse.Namespace) -> int:
    run_dir, out = args.run, args.out
    saved, _ = read_run_config(run_dir, "export")
    recording = run_dir / RECORDING
    if not recording.is_file():
        raise UsageError(f"export {run_dir}: no {RECORDING} in it (was the run made with --rerun off?)")
    check_out(out)
    # Imported only now: rerun and pyarrow are what this command alone needs.
    from devlearn.recording.lerobot import write_lerobot
    from devlearn.recording.rerun_tries import RecordingError, read_tries

    start = time.perf_counter()
    try:
        tries = read_tries(recording)
    except RecordingError as e:
        raise UsageError(f"export {recording}: {e}") from None
    # Written beside --out, then moved onto it: an interrupted export leaves no half dataset.
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        info = write_lerobot(tries, tmp, robot_type=f"devlearn-{saved['backend']}")
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(f"{out}: {info['total_episodes']} episodes, {info['total_frames']} frames, "
          f"{sum(p.stat().st_size for p in out.rglob('*') if p.is_file()) / 1e6:.1f} MB "
          f"in {time.perf_counter() - start:.1f} s (LeRobot {info['codebase_version']})", file=sys.stderr)
    return 0
