"""The ODrive wheel base inside a robot_hal.Robot: lifecycle wiring and the HAL conformance checker."""

from __future__ import annotations

import numpy as np
import pytest

import robot_hal
from backends.emulated.odrive import OdriveEmulator
from backends.serial.odrive import CanConfig, OdriveWheelBase
from robot_hal.configfile import build


class _Joints:
    """Position joints that reach their goal at once (the head and arm are not under test here)."""

    def _read_positions(self):
        return dict(self._q)

    def _write_goals(self, goals):
        self._q.update(goals)


class _Head(_Joints, robot_hal.StereoHead):
    def __init__(self, *args):
        super().__init__(*args)
        self._q = {n: s.home for n, s in self.specs.items()}

    @property
    def camera_model(self):
        return robot_hal.CameraConfig(width=32, height=24).model()

    def _capture(self):
        image = np.zeros((24, 32, 3), np.uint8)
        t = self.clock.now()
        return robot_hal.StereoFrame(image, image.copy(), t, t, self._read_positions())


class _Arm(_Joints, robot_hal.Arm):
    def __init__(self, *args):
        super().__init__(*args)
        self._q = {n: s.home for n, s in self.specs.items()}

    def _tactile(self):
        return robot_hal.TactileReading(False, 0.0, self.clock.now())


class _Playground(robot_hal.Playground):
    regions = {"reach": robot_hal.Region(0.2, 0.3), "beyond_reach": robot_hal.Region(0.5, 1.0)}

    def place_in_gripper(self): ...
    def scatter(self, n, region): return 0
    def remove_toys(self): ...
    def reset(self): ...


class WheelsOnCanRobot(robot_hal.Robot):
    """What the serial robot does with its wheels when its config says wheels = "odrive"."""

    backend = "test-can"

    def __init__(self, can_config: CanConfig, clock: robot_hal.Clock):
        super().__init__(clock, "can-test")
        spec = robot_hal.JointSpec
        joint = [self.clock, self.lifecycle, self.counters]
        self.head = _Head([spec("pan", -1, 1, 0.6, 3), spec("tilt", -1, 0.4, 0.6, 3)], *joint)
        self.arm = _Arm([spec(n, -1, 1, 1, 2) for n in robot_hal.ARM_JOINTS], *joint)
        wheels = [spec(n, -10, 10, 12, 4) for n in robot_hal.WHEELS]
        self.base = OdriveWheelBase(can_config, wheels, *joint, deadman_s=0.2)
        self.playground = _Playground()

    @classmethod
    def from_config(cls, path=None, *, seed=0, **options):
        raise NotImplementedError

    def _connect(self):
        self.base.connect()

    def _enable(self):
        self.base.enable()

    def _disable(self):
        self.base.disable()

    def _close(self):
        self.base.close()


@pytest.mark.parametrize("timing", ["host", "wall"])
def test_conformance_checker_passes_with_can_wheels(channel, h, timing):
    """On the host clock (the emulated robot's) and on the wall (the real robot's threads)."""
    config = build(CanConfig, h.can_table(channel), source="test.toml", key="can")
    clock = h.clock if timing == "host" else robot_hal.WallClock()
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD,
                        clock=clock if timing == "host" else None) as emu:
        robot = WheelsOnCanRobot(config, clock)
        with robot:
            report = robot_hal.check_robot(robot)
            assert report.ok, [f"{c.name}: {c.detail}" for c in report.failures]
            assert robot.counters.deadman_stops == 1  # the checker's deadman check, on our supervisor
            result = robot.base.drive({"m1": 0.5, "m2": 0.5})
            assert result.reached
        assert robot.state == "closed"
        # The nodes take the last frames in on their next tick (on the wall, whenever a busy machine
        # schedules the emulator's thread).
        assert h.wait_until_on(lambda: h.nodes_idle(emu), 1.0, clock=clock) is not None
