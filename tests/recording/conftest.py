"""One micro run (all five stages and the evaluation, ~30 s) whose recording the tests read back."""

import json
import subprocess
import sys

import pytest

from .helpers import MICRO, Recording, cli, free_port, wait_listening


@pytest.fixture(scope="session")
def micro_run(tmp_path_factory):
    """The micro run, served live on a loopback port while it writes its file, with a viewer-side
    client (Rerun's own CLI, saving what it receives) connected during the run."""
    root = tmp_path_factory.mktemp("micro")
    out, received = root / "run", root / "client.rrd"
    port = free_port()
    run = subprocess.Popen(cli("--backend", "sim", "--profile", MICRO, "--out", str(out), "--rerun", "serve",
                               "--rerun-bind", f"127.0.0.1:{port}"),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    client = None
    try:
        wait_listening(port, run, 120)
        client = subprocess.Popen([sys.executable, "-m", "rerun", "--bind", "127.0.0.1", "--port", str(free_port()),
                                   f"rerun+http://127.0.0.1:{port}/proxy", "--save", str(received)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        stdout, stderr = run.communicate(timeout=600)
        client.wait(60)  # it stops when the server goes away with the run
    finally:
        for proc in (run, client):
            if proc is not None and proc.poll() is None:
                proc.kill()
    assert run.returncode == 0, stderr[-3000:]
    return {"dir": out, "report": json.loads((out / "report.json").read_text()), "stderr": stderr,
            "stdout": stdout, "received": received, "port": port}


@pytest.fixture(scope="session")
def recording(micro_run):
    return Recording(micro_run["dir"] / "recording.rrd")
