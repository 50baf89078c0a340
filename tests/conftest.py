"""Every test leaves Ctrl-C as it found it: Python's handler installed, SIGINT neither blocked nor
ignored. A test that left it otherwise would make the later SIGINT tests of its worker fail (and
every program it starts inherit a blocked or ignored SIGINT); this names the one that did it. On a
loaded machine the torque-off and experiment Ctrl-C tests once failed so, on one xdist worker."""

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
