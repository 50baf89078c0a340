"""Hold SIGINT and SIGTERM while torque goes off: a second Ctrl-C, or a SIGTERM, arriving then would
otherwise raise in the middle of it and leave servos torqued and wheels turning."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

HELD = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def signals_held() -> Iterator[None]:
    """Inside, SIGINT and SIGTERM are only noted; on the way out the previous handlers come back and
    each noted signal is raised again, once, so it takes effect after the body finished.

    Python runs signal handlers in the main thread only, so replacing the handlers (not masking the
    signals, which another thread could then receive) defers them. Elsewhere it holds nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    previous = {}
    for signum in HELD:
        try:
            previous[signum] = signal.signal(signum, lambda n, _frame: noted.append(n))
        except (ValueError, OSError):  # not settable here (an embedded interpreter): leave it be
            continue
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)
