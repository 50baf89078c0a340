"""Screenshot a run's recording in the Rerun web viewer, in headless Chromium (Playwright).

Run it with a Python that has Playwright (kept out of devlearn's own environment), pointing at the
Python that has rerun-sdk:

    python3 -m venv /tmp/pw && /tmp/pw/bin/pip install playwright     # once
    apt-get install -y chromium                                       # once (Debian)
    /tmp/pw/bin/python docs/recording/screenshot.py runs/RUN --rerun-python .venv/bin/python

The viewer (``python -m rerun --serve-web``) listens on 127.0.0.1 only and is stopped at the end.
"""

from __future__ import annotations

import argparse
import base64
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise SystemExit(f"screenshot: the viewer did not listen on 127.0.0.1:{port} within {timeout:g} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a run folder (its recording.rrd) or an .rrd file")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("quick-run.png"))
    parser.add_argument("--rerun-python", default=sys.executable, help="a Python with rerun-sdk 0.41")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--wait", type=float, default=40.0, help="seconds to let the viewer load and draw")
    parser.add_argument("--size", default="1800x1100", help="viewport WxH")
    parser.add_argument("--file-blueprint", action="store_true",
                        help="use the recording's own blueprint (default: devlearn's, with the sim truth shown)")
    parser.add_argument("--click", default=None, metavar="X,Y", help="click there before the screenshot")
    args = parser.parse_args()
    rrd = args.run if args.run.suffix == ".rrd" else args.run / "recording.rrd"
    if not rrd.is_file():
        raise SystemExit(f"screenshot: {rrd} not found")
    from playwright.sync_api import sync_playwright

    web, grpc = free_port(), free_port()
    # The default blueprint with the simulator's truth shown, so the picture has the real toys too.
    blueprint = Path(tempfile.mkdtemp()) / "truth.rbl"
    if not args.file_blueprint:
        code = "import sys; from devlearn.recording.rerun_sink import default_blueprint; "
        subprocess.run([args.rerun_python, "-c", code +
                        "default_blueprint(show_truth=True).save('devlearn', sys.argv[1])", str(blueprint)], check=True)
    viewer = subprocess.Popen([args.rerun_python, "-m", "rerun", "--serve-web", "--bind", "127.0.0.1",
                               "--web-viewer-port", str(web), "--port", str(grpc), str(rrd),
                               *([] if args.file_blueprint else [str(blueprint)])],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    width, height = (int(v) for v in args.size.split("x"))
    try:
        wait_for_port(web, 30)
        wait_for_port(grpc, 30)
        url = f"http://127.0.0.1:{web}/?url={quote(f'rerun+http://127.0.0.1:{grpc}/proxy', safe='')}"
        with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
            # A fresh profile each time (Playwright passes it as --user-data-dir).
            browser = pw.chromium.launch_persistent_context(
                profile, executable_path=args.chromium, args=CHROMIUM_ARGS, headless=True,
                viewport={"width": width, "height": height})
            page = browser.new_page()
            page.goto(url)
            time.sleep(args.wait)
            if args.click:
                x, y = (float(v) for v in args.click.split(","))
                page.mouse.click(x, y)
                time.sleep(3)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            # Through CDP: Playwright's own screenshot waits for a quiet frame, and the viewer never rests.
            shot = page.context.new_cdp_session(page).send("Page.captureScreenshot", {"format": "png"})
            args.out.write_bytes(base64.b64decode(shot["data"]))
            browser.close()
    finally:  # python -m rerun execs the viewer binary as a child: stop the whole group we started
        os.killpg(viewer.pid, signal.SIGTERM)
        try:
            viewer.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(viewer.pid, signal.SIGKILL)
    print(f"screenshot: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
