"""The emulated robot's timelines. ``HostClock`` (the default): time the host's requests drive, which
never races the wall. ``ScaledClock``: a wall clock that runs ``scale`` times faster (real time at 1),
for the bus benchmark and for devices that live on the wall clock (ODrive wheels on CAN).

ScaledClock:

The emulator's servos move on it, the serial backend's HAL (moves, timeouts, the wheel deadman, the
servos' bus watchdog) waits on it, and the digital twin steps its physics on it, so every duration
the robot sees keeps its meaning; only the wall time it costs shrinks. What does not shrink is the
host's own work (packet handling, rendering, learning): measured on this clock it looks ``scale``
times slower than it is, which is the honest price of the speed-up.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class ScaledClock:
    """``now()`` = start + scale x wall seconds since construction; ``sleep(s)`` sleeps s / scale."""

    def __init__(self, scale: float = 1.0, start: float | None = None):
        if not scale > 0:
            raise ValueError(f"time scale must be positive, got {scale}")
        self.scale = float(scale)
        self._wall0 = time.monotonic()
        self._t0 = self._wall0 if start is None else float(start)

    def now(self) -> float:
        return self._t0 + (time.monotonic() - self._wall0) * self.scale

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self.scale)


class HostClock:
    """Emulated time driven by the host's requests, never by the wall: it stands still while the host
    computes, and advances by exactly what the host sleeps and by the modelled wire time of each bus
    transaction (the emulator calls ``advance``). A busy host therefore makes a run slower, never
    different: no reply is late, no physics step is dropped.

    ``now()`` and ``sleep()`` first call ``settle`` (set by the emulated robot: wait until the
    emulator has handled every byte the host sent), so a sync write that needs no reply takes effect
    at the time it was sent, not at whatever time the emulator thread got to it. The emulator's own
    thread reads ``time()``, which does not wait.
    """

    scale = 1.0  # emulated seconds per slept second (the wall does not enter)

    def __init__(self, start: float = 0.0):
        self._t = float(start)
        self._lock = threading.Lock()
        self.settle: Callable[[], None] | None = None

    def time(self) -> float:
        with self._lock:
            return self._t

    def advance(self, seconds: float) -> None:
        if seconds > 0:
            with self._lock:
                self._t += seconds

    def now(self) -> float:
        if self.settle is not None:
            self.settle()
        return self.time()

    def sleep(self, seconds: float) -> None:
        if self.settle is not None:
            self.settle()
        self.advance(seconds)
        time.sleep(0)  # let the emulator's and other threads run, as a real sleep would
