"""The serial backend's cameras against the emulator: the twin's PyBullet world rendered from its head."""

from __future__ import annotations

from collections.abc import Mapping

from backends.emulated.twin.twin import DigitalTwin
from backends.serial.cameras import CameraSource, StereoImages
from backends.sim.camera_noise import NoisyStereo
from backends.sim.cameras import StereoRenderer
from robot_hal import Clock, HalConnectionError, StereoCameraModel


class TwinCameraSource(CameraSource):
    """Both eyes rendered (TinyRenderer and the sim's sensor noise) at the instant of the grab, from where the
    emulated head really is. The ``head`` state the backend read just before is not used to pose the
    view: like a real camera, the twin sees the truth, and the backend pairs the frame with its read."""

    def __init__(self, twin: DigitalTwin, model: StereoCameraModel, clock: Clock):
        super().__init__(model.left.width, model.left.height, clock)
        self.twin = twin
        self.model = model
        self._renderer: StereoRenderer | None = None
        self._sensors: NoisyStereo | None = None

    def describe(self, eyes: tuple[str, ...]) -> str:
        return super().describe(eyes) + " (the digital twin's render)"

    def open(self) -> None:
        if not self.twin.world.connected:
            raise HalConnectionError("twin cameras: the digital twin is not attached to the emulator")
        cfg = self.twin.config
        self._renderer = StereoRenderer(self.twin.world, self.model, cfg.camera_near, cfg.camera_far)
        self._sensors = NoisyStereo(self.twin.world, self.model)

    def close(self) -> None:
        self._renderer = None

    def grab(self, head: Mapping[str, float] | None = None) -> StereoImages:
        if self._renderer is None or not self.twin.world.connected:
            raise HalConnectionError("twin cameras: not open")
        with self.twin.lock:
            self.twin.sync(self.twin.now())
            stamp = self.clock.now()
            left, right = self._sensors.apply(*self._renderer.render())
        return StereoImages(left, right, stamp, stamp)
