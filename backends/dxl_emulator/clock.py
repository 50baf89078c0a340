"""A wall clock that runs ``scale`` times faster: the timeline of an emulated robot sped up.

The emulator's servos move on it, the serial backend's HAL (moves, timeouts, the wheel deadman, the
servos' bus watchdog) waits on it, and the digital twin steps its physics on it, so every duration
the robot sees keeps its meaning; only the wall time it costs shrinks. What does not shrink is the
host's own work (packet handling, rendering, learning): measured on this clock it looks ``scale``
times slower than it is, which is the honest price of the speed-up.
"""

from __future__ import annotations

import time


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
