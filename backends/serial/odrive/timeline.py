"""The clock a host-driven emulation hands the CAN driver (and the ODrive emulator) instead of the wall.

On such a clock (``backends.emulated.clock.HostClock``) time moves only when its owner sleeps or
transacts, so no thread can wait on it: whatever must happen every so many seconds is handed to the
clock (``every``), which runs it in its owner's thread at its due times, in time order.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable


@runtime_checkable
class SchedulingClock(Protocol):
    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...

    def every(self, period: float, callback: Callable[[float], None]) -> Callable[[], None]:
        """Call ``callback(t)`` every ``period`` seconds of this clock; returns what cancels it."""
        ...
