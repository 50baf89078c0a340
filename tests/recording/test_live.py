"""``--rerun serve``: a viewer on loopback receives the run while it runs, and the file is written too."""

import subprocess
import sys

from .helpers import MICRO, Recording, cli


def test_a_loopback_client_receives_the_served_run_and_the_file_is_written(micro_run):
    assert micro_run["received"].is_file(), "the client saved nothing"
    received = Recording(micro_run["received"])
    assert any(e.startswith("/lcas/") for e in received.rows), sorted(received.rows)[:20]
    assert received.rows.get("/camera/left/image")
    assert (micro_run["dir"] / "recording.rrd").stat().st_size > 100_000
    assert f"serving the recording live at rerun+http://127.0.0.1:{micro_run['port']}/proxy" in micro_run["stderr"]


def test_rerun_bind_needs_serve_and_a_port(tmp_path):
    for extra, needle in ((["--rerun-bind", "127.0.0.1:9"], "only with --rerun serve"),
                          (["--rerun", "serve", "--rerun-bind", "localhost"], "HOST:PORT")):
        done = subprocess.run(cli("--backend", "sim", "--profile", MICRO, "--out", str(tmp_path / "x"), *extra),
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and needle in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "x").exists(), "a usage error makes no run folder"


def test_view_without_a_display_prints_the_commands(micro_run):
    env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp"}
    done = subprocess.run([sys.executable, "-m", "devlearn", "view", str(micro_run["dir"])], capture_output=True,
                          text=True, timeout=60, env=env)
    assert done.returncode == 0, done.stderr
    assert "no display" in done.stderr
    assert str((micro_run["dir"] / "recording.rrd").resolve()) in done.stdout
    assert "--serve-web" in done.stdout and "ssh -L" in done.stdout and "127.0.0.1" in done.stdout
