"""``devlearn view RUN``: open a run's Rerun recording in the viewer.

With a display the native viewer opens (bound to 127.0.0.1). Without one, ``--web`` serves the web
viewer on 127.0.0.1 for an SSH tunnel, and otherwise the exact commands to run elsewhere are printed.
"""

from __future__ import annotations

import argparse
import os
import shlex
import socket
import subprocess
import sys
from pathlib import Path

from devlearn.errors import UsageError

WEB_PORT = 9090
GRPC_PORT = 9876


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", type=Path, metavar="RUN", help="a run folder (or an .rrd file)")
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer on 127.0.0.1 (open it through an SSH tunnel) instead of "
                             "opening the native viewer")
    parser.add_argument("--print", dest="print_only", action="store_true",
                        help="only print the commands that open the recording")
    parser.set_defaults(func=run)


# The first bytes of an .rrd file (Rerun's stream header); the SDK pinned here writes RRF2, older
# ones RRF0 and RRF1 (its viewer then names the version it wants).
RRD_MAGICS = (b"RRF0", b"RRF1", b"RRF2")


def check_recording(path: Path) -> Path:
    """``path`` if it is a readable file with Rerun's header, else one line saying what it is."""
    try:
        with path.open("rb") as f:
            head = f.read(4)
    except IsADirectoryError:
        raise UsageError(f"view {path}: is a folder, not an .rrd recording") from None
    except FileNotFoundError:
        what = "a link to nothing" if path.is_symlink() else "no such file"
        raise UsageError(f"view {path}: {what}") from None
    except OSError as e:  # a symlink loop, no permission
        raise UsageError(f"view {path}: cannot read it ({e.strerror or e})") from None
    if head not in RRD_MAGICS:
        what = "is empty" if not head else f"starts with {head!r}, not Rerun's header RRF2"
        raise UsageError(f"view {path}: not a Rerun recording (it {what})")
    return path


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:  # a dangling link: check_recording says so if it is the one chosen
        return 0.0


def find_recording(run: Path) -> Path:
    """The run's recording: ``recording.rrd``, else its newest ``recording*.rrd`` (a resumed run's)."""
    if run.suffix == ".rrd" or run.is_symlink() and not run.is_dir() or run.is_file():
        return check_recording(run)
    if not run.is_dir():
        raise UsageError(f"view {run}: no such run folder or .rrd file")
    found = sorted(run.glob("recording*.rrd"), key=lambda p: (p.name != "recording.rrd", -_mtime(p)))
    if not found:
        raise UsageError(f"view {run}: no recording*.rrd in it (was the run made with --rerun off?)")
    return check_recording(found[0])


def has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_command(recording: Path, web: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "rerun", "--bind", "127.0.0.1"]
    if web:
        cmd += ["--serve-web", "--web-viewer-port", str(WEB_PORT), "--port", str(GRPC_PORT)]
    return [*cmd, str(recording)]


def instructions(recording: Path) -> str:
    path = recording.resolve()
    host = socket.gethostname()
    return "\n".join([
        f"recording: {path} ({path.stat().st_size / 1e6:.1f} MB)",
        "on a machine with a display and rerun-sdk 0.41 (pip install 'rerun-sdk>=0.41,<0.42'):",
        f"  scp {host}:{shlex.quote(str(path))} . && rerun {shlex.quote(path.name)}",
        "or in a browser, served from here and opened through an SSH tunnel:",
        f"  here:       {shlex.join(viewer_command(path, web=True))}",
        f"  your side:  ssh -L {WEB_PORT}:127.0.0.1:{WEB_PORT} -L {GRPC_PORT}:127.0.0.1:{GRPC_PORT} {host}",
        f"  then open:  http://127.0.0.1:{WEB_PORT}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{GRPC_PORT}%2Fproxy",
    ])


def run(args: argparse.Namespace) -> int:
    recording = find_recording(args.run)
    if args.print_only or (not args.web and not has_display()):
        if not args.print_only:
            print("devlearn view: no display here (DISPLAY/WAYLAND_DISPLAY unset)", file=sys.stderr)
        print(instructions(recording))
        return 0
    cmd = viewer_command(recording, web=args.web)
    if args.web:
        print(f"serving {recording} at http://127.0.0.1:{WEB_PORT} (Ctrl-C stops it)", file=sys.stderr)
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130
