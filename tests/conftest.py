"""Every test starts with Ctrl-C as an interactive user has it, and leaves it as it found it.

A shell without job control starts a background job (``sh -c 'pytest &'``, a CI script's ``&``) with
SIGINT ignored, and Python then installs no KeyboardInterrupt handler: the torque-off and experiment
Ctrl-C tests failed so on a loaded machine ("DID NOT RAISE KeyboardInterrupt", Ctrl-C ignored by the
runs the test started, which inherit the ignore). The suite therefore installs Python's handler at
start (the programs it starts then get the default disposition, and theirs). A test that changes the
handler, the mask or the disposition and leaves it so is named by the fixture below."""

from __future__ import annotations

import signal
import sys

import pytest

import devlearn  # noqa: F401  (first: it pins the numerics before NumPy loads, as the devlearn command does)


def _ctrl_c_state() -> tuple[bool, bool, bool]:
    """(Python's handler installed, SIGINT blocked in this thread, SIGINT ignored by the process)."""
    blocked = signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    with open("/proc/self/status") as f:
        ignored = next(int(line.split()[1], 16) for line in f if line.startswith("SigIgn:")) >> (signal.SIGINT - 1) & 1
    return signal.getsignal(signal.SIGINT) is signal.default_int_handler, blocked, bool(ignored)


def pytest_configure(config):
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def _ctrl_c_left_as_found():
    if not sys.platform.startswith("linux"):
        yield
        return
    before = _ctrl_c_state()
    yield
    after = _ctrl_c_state()
    if after != before:
        pytest.fail(f"this test changed Ctrl-C: (handler installed, blocked, ignored) {before} -> {after}")
