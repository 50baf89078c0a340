"""Where a Rerun recording goes, and the processes and ports that takes: the .rrd file, a gRPC server
a viewer connects to, a viewer spawned on loopback, a viewer already running elsewhere; at the end
the final flush and the file's compaction. ``RerunSink`` only logs; this module does the plumbing."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlparse

import rerun as rr

Mode = Literal["save", "spawn", "connect", "serve"]
MODES = ("save", "spawn", "connect", "serve")
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"


class RerunSinkError(RuntimeError):
    """The recording cannot go where it was asked to (one line for the CLI)."""


def has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def reachable(host: str, port: int, timeout: float) -> str | None:
    """None if something accepts TCP connections at host:port, else why not."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except OSError as exc:
        return exc.strerror or str(exc)


def bindable(host: str, port: int) -> str | None:
    """None if this process could listen at host:port now, else why not. A socket that holds the
    port without listening refuses connections, so only binding it tells that it is taken. Options
    as a server's (SO_REUSEADDR, as Rerun's sets it): a closed connection's TIME_WAIT is no obstacle."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        return exc.strerror or str(exc)
    family, kind, proto, _, address = infos[0]
    try:
        with socket.socket(family, kind, proto) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(address)
            s.listen(1)
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def check_servable(host: str, port: int) -> None:
    """RerunSinkError (one line) unless ``--rerun serve`` could listen at host:port now."""
    why = "already in use" if reachable(host, port, 0.2) is None else bindable(host, port)
    if why is not None:
        raise RerunSinkError(f"rerun serve: cannot listen at {host}:{port} ({why}); pick another port with "
                             "--rerun-bind HOST:PORT")


def warn_on_stderr(text: str) -> None:
    print(f"devlearn: warning: {text}", file=sys.stderr, flush=True)


def one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class RerunLink:
    """The sinks of one recording stream for a mode (see ``RerunSink``), opened by :meth:`open` and
    ended by :meth:`close`. ``url`` is where a viewer connects (serve) or what is streamed to
    (connect, spawn); ``viewer`` the process spawn mode started, if it had to."""

    def __init__(self, mode: Mode, path: str | os.PathLike | None = None, url: str | None = None,
                 bind: tuple[str, int] | None = None, connect_timeout: float = 2.0, flush_timeout: float = 10.0,
                 warn: Callable[[str], None] = warn_on_stderr):
        if mode not in MODES:
            raise ValueError(f"rerun sink: mode must be save, spawn, connect or serve, got {mode!r}")
        if mode == "save" and path is None:
            raise ValueError("rerun sink: mode 'save' needs a path for the .rrd file")
        self.mode = mode
        self.path = Path(path) if path is not None else None
        self.url: str | None = url if mode == "connect" else None
        self.bind = bind
        self.connect_timeout = float(connect_timeout)
        self.flush_timeout = float(flush_timeout)
        self.warn = warn
        self.viewer: subprocess.Popen | None = None

    def open(self, rec: rr.RecordingStream, blueprint: Any) -> None:
        """Attach every sink the mode asks for to ``rec``: a viewer that cannot be reached costs one
        warning line and the file goes on; nothing at all to record to is an error."""
        sinks: list[Any] = []
        if self.mode == "serve":  # before the file is made: a port that cannot be served leaves nothing
            host, port = self.bind or ("127.0.0.1", DEFAULT_PORT)
            check_servable(host, port)
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise RerunSinkError(f"rerun: cannot write {self.path}: {exc.strerror or exc}") from None
            sinks.append(rr.FileSink(str(self.path)))
        if self.mode == "serve":
            sinks.append(rr.GrpcServerSink(bind_ip=host, port=port))
            shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
            self.url = f"rerun+http://{shown}:{port}/proxy"
        elif self.mode == "spawn":
            port = (self.bind or ("127.0.0.1", DEFAULT_PORT))[1]
            self.url = f"rerun+http://127.0.0.1:{port}/proxy"
            self._spawn_viewer(port)
            self._add_grpc(sinks)
        elif self.mode == "connect":
            self.url = self.url or DEFAULT_URL
            self._add_grpc(sinks)
        if not sinks:
            raise RerunSinkError(f"rerun {self.mode}: nothing to record to (no file, and the viewer is unreachable)")
        try:
            rec.set_sinks(*sinks, default_blueprint=blueprint)
        except Exception as exc:  # the SDK raises plain RuntimeErrors from its native core
            raise RerunSinkError(f"rerun {self.mode} failed: {exc}; try --rerun save") from exc

    def _spawn_viewer(self, port: int) -> None:
        if not has_display():
            raise RerunSinkError(
                "rerun spawn: no display to open the viewer on (DISPLAY/WAYLAND_DISPLAY unset); "
                "use --rerun serve and connect a viewer from another machine, or --rerun save")
        if reachable("127.0.0.1", port, 0.2) is None:  # a viewer is there already
            return
        self.viewer = subprocess.Popen(
            [sys.executable, "-m", "rerun", "--bind", "127.0.0.1", "--port", str(port), "--expect-data-soon"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + max(self.connect_timeout, 10.0)
        while (reachable("127.0.0.1", port, 0.2) is not None and time.monotonic() < deadline
               and self.viewer.poll() is None):  # a viewer that could not start does not listen
            time.sleep(0.1)

    def _add_grpc(self, sinks: list) -> None:
        url = self.url
        parsed = urlparse(url)
        if parsed.scheme not in ("rerun", "rerun+http", "rerun+https") or not parsed.hostname:
            raise RerunSinkError(f"rerun connect {url}: expected rerun+http://HOST:PORT/proxy")
        port = parsed.port or (443 if parsed.scheme == "rerun+https" else DEFAULT_PORT)
        why = reachable(parsed.hostname, port, self.connect_timeout)
        if why is not None:
            self.warn(f"rerun viewer at {url} unreachable ({why}); recording to the file only")
            return
        sinks.append(rr.GrpcSink(url))

    def close(self, rec: rr.RecordingStream) -> None:
        """Flush (bounded by ``flush_timeout``) and disconnect, which writes the .rrd footer; then
        compact the file. Never raises: a viewer that stopped answering is one warning line."""
        try:
            rec.flush(timeout_sec=self.flush_timeout)
        except Exception as exc:
            self.warn(f"rerun: the live stream failed at the final flush (limit {self.flush_timeout:g} s): "
                      f"{one_line(exc)}; the file is complete, the viewer may miss the last records")
        try:
            rec.disconnect()
        except Exception as exc:
            self.warn(f"rerun: disconnect failed ({one_line(exc)})")
        if self.path is not None and self.path.is_file():
            self._compact()

    def _compact(self) -> None:
        """Merge the file's many small chunks (a few seconds each) into few: 3-4x smaller, and a
        viewer loads it faster. Kept as written if Rerun's optimizer fails or takes too long."""
        tmp = self.path.with_name(self.path.name + ".compact")
        try:
            subprocess.run([sys.executable, "-m", "rerun", "rrd", "optimize", str(self.path), "-o", str(tmp)],
                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           check=True, timeout=max(60.0, self.flush_timeout))
            os.replace(tmp, self.path)
        except (OSError, subprocess.SubprocessError) as exc:
            tmp.unlink(missing_ok=True)
            self.warn(f"rerun: could not compact {self.path} ({one_line(exc)}); it is kept as written")
