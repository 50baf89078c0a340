"""The emulated robot's timelines. ``HostClock`` (the default): time the host's requests drive, which
never races the wall; it also runs the periodic work of devices no thread can wait on it for (the
ODrive nodes on CAN and the CAN driver's supervisor). ``ScaledClock``: a wall clock that runs
``scale`` times faster (real time at 1), for the bus benchmark.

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
from dataclasses import dataclass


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


@dataclass
class _Timer:
    start: float
    period: float
    callback: Callable[[float], None]
    order: int
    calls: int = 0

    @property
    def due(self) -> float:
        return self.start + (self.calls + 1) * self.period  # no drift from adding periods up


class HostClock:
    """Emulated time driven by the host's requests, never by the wall: it stands still while the host
    computes, and advances by exactly what the host sleeps and by the modelled wire time of each bus
    transaction (the emulator calls ``advance``). A busy host therefore makes a run slower, never
    different: no reply is late, no physics step is dropped.

    ``now()`` and ``sleep()`` first call ``settle`` (set by the emulated robot: wait until the
    emulator has handled every byte the host sent), so a sync write that needs no reply takes effect
    at the time it was sent, not at whatever time the emulator thread got to it. The emulator's own
    thread reads ``time()``, which does not wait.

    Periodic work (``every``) runs in the host's thread, inside ``sleep()`` (at each due time on the
    way, the clock set to it) and ``now()`` (what a transaction's wire time made due), in time order.
    """

    scale = 1.0  # emulated seconds per slept second (the wall does not enter)

    def __init__(self, start: float = 0.0):
        self._t = float(start)
        self._lock = threading.Lock()
        self.settle: Callable[[], None] | None = None
        self._timers: list[_Timer] = []
        self._added = 0
        self._running = threading.RLock()  # one thread runs the timers, and not from inside one
        self._in_timer = False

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
        self._run_timers(self.time())
        return self.time()

    def sleep(self, seconds: float) -> None:
        if self.settle is not None:
            self.settle()
        end = self.time() + max(seconds, 0.0)
        self._run_timers(end)
        with self._lock:
            self._t = max(self._t, end)
        time.sleep(0)  # let the emulator's and other threads run, as a real sleep would

    def every(self, period: float, callback: Callable[[float], None]) -> Callable[[], None]:
        """Call ``callback(t)`` at t = now + period, now + 2 period, ...; returns what cancels it.
        ``callback`` must not raise (it runs inside whatever host code read the clock) nor sleep."""
        if not period > 0:
            raise ValueError(f"timer period must be positive, got {period}")
        with self._running:
            self._added += 1
            timer = _Timer(self.time(), float(period), callback, self._added)
            self._timers.append(timer)

        def cancel() -> None:
            with self._running:
                if timer in self._timers:
                    self._timers.remove(timer)

        return cancel

    def _run_timers(self, until: float) -> None:
        with self._running:
            if self._in_timer:
                return
            self._in_timer = True
            try:
                while self._timers:
                    timer = min(self._timers, key=lambda t: (t.due, t.order))
                    due = timer.due
                    if due > until:
                        return
                    timer.calls += 1
                    with self._lock:
                        self._t = max(self._t, due)
                    timer.callback(due)
            finally:
                self._in_timer = False
