"""The emulated robot's camera fault: a capture pipeline that hangs and keeps returning its last frame."""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping

from backends.serial.cameras import CameraSource, StereoImages

log = logging.getLogger("backends.emulated")


class FreezingCameraSource(CameraSource):
    """``source`` until the emulator's time ``now()`` reaches ``at``; from then on, the last pair it
    gave, freshly stamped, as a driver that returns its old buffer does."""

    def __init__(self, source: CameraSource, at: float, now: Callable[[], float]):
        super().__init__(source.width, source.height, source.clock)
        self.source = source
        self.live = source.live
        self.at = at
        self.now = now
        self._last: StereoImages | None = None
        self.frozen = False

    def describe(self, eyes: tuple[str, ...]) -> str:
        return self.source.describe(eyes)

    def open(self) -> None:
        self.source.open()

    def close(self) -> None:
        self.source.close()

    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        if self._last is None or self.now() < self.at:
            self._last = self.source.grab(head)
            return self._last
        if not self.frozen:
            self.frozen = True
            log.info("emulator: frozen_camera at %.2f s", self.now())
        stamp = self.clock.now()
        return StereoImages(self._last.left.copy(), self._last.right.copy(), stamp, stamp)
