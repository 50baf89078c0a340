"""An in-memory robot: the fastest tier of fakes (STYLE.md §8). Joints slew toward their goals at
their speed limits on a manual clock, images are a flat grey, no physics. It exists to test the HAL
base classes and code that needs a robot but no world; use ``sim`` for anything that must see."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from devlearn_config import shipped

from robot_hal import (
    Arm,
    ManualClock,
    Playground,
    Region,
    Robot,
    RobotDescription,
    StereoCameraModel,
    StereoFrame,
    StereoHead,
    TactileReading,
    WheelBase,
    WheelOdometry,
    configfile,
)

DEFAULT_CONFIG = shipped("sim.toml")


class _SlewingClock(ManualClock):
    """Advances time in small steps and lets the robot's joints move in between."""

    def __init__(self, step: float = 0.01):
        super().__init__()
        self.step = step
        self.robot: MemoryRobot | None = None

    def sleep(self, seconds: float) -> None:
        while seconds > 1e-12:
            dt = min(self.step, seconds)
            super().sleep(dt)
            seconds -= dt
            if self.robot is not None:
                self.robot._advance(dt)


class _Joints:
    def _init_state(self) -> None:
        self.q = {n: s.home for n, s in self.specs.items()}
        self.goal = dict(self.q)
        self.effort: dict[str, float] = {}

    def _read_positions(self) -> dict[str, float]:
        return dict(self.q)

    def _write_goals(self, goals: dict[str, float]) -> None:
        self.goal.update(goals)

    def _set_effort(self, fractions: dict[str, float]) -> None:
        # Nothing pushes back on these joints, so a torque limit changes nothing; it is only recorded.
        self.effort.update(fractions)

    def _advance(self, dt: float, torque: bool) -> None:
        if not torque:
            return
        for n, g in self.goal.items():
            step = self.specs[n].max_velocity * dt
            self.q[n] += max(-step, min(step, g - self.q[n]))


class MemoryHead(_Joints, StereoHead):
    def __init__(self, desc: RobotDescription, *args):
        super().__init__(desc.specs("head"), *args)
        self._model = desc.camera.model()
        self._init_state()

    @property
    def camera_model(self) -> StereoCameraModel:
        return self._model

    def _capture(self) -> StereoFrame:
        cam = self._model.left
        image = np.full((cam.height, cam.width, 3), 128, dtype=np.uint8)
        t = self.clock.now()
        return StereoFrame(image, image.copy(), t, t, self._read_positions())


class MemoryArm(_Joints, Arm):
    def __init__(self, desc: RobotDescription, *args):
        super().__init__(desc.specs("arm"), *args)
        self._init_state()

    def _tactile(self) -> TactileReading:
        return TactileReading(False, 0.0, self.clock.now())


class MemoryWheels(WheelBase):
    def __init__(self, desc: RobotDescription, *args):
        super().__init__(desc.specs("wheels"), *args, deadman_s=desc.deadman_s)
        self.velocity = {n: 0.0 for n in self.names}
        self.position = {n: 0.0 for n in self.names}

    def _write_velocities(self, velocities: dict[str, float]) -> None:
        self.velocity.update(velocities)

    def _read_odometry(self) -> WheelOdometry:
        return WheelOdometry(dict(self.position), dict(self.velocity), self.clock.now())

    def _advance(self, dt: float) -> None:
        for n, v in self.velocity.items():
            self.position[n] += v * dt
        self._service()


class MemoryPlayground(Playground):
    """Keeps a list of where toys were put; nothing can see them."""

    def __init__(self, desc: RobotDescription, rng: np.random.Generator):
        self.regions = desc.regions
        self.rng = rng
        self.toys: list[tuple[float, float]] = []
        self.in_gripper = False

    def place_in_gripper(self) -> None:
        self.in_gripper = True

    def scatter(self, n: int, region: Region) -> int:
        r = self.rng.uniform(region.r_min, region.r_max, n)
        b = self.rng.uniform(region.bearing_min, region.bearing_max, n)
        self.toys += list(zip(r * np.cos(b), r * np.sin(b), strict=True))
        return n

    def remove_toys(self) -> None:
        self.toys.clear()
        self.in_gripper = False

    def reset(self) -> None:
        self.remove_toys()


class MemoryRobot(Robot):
    backend = "memory"
    default_config = DEFAULT_CONFIG

    def __init__(self, desc: RobotDescription, seed: int = 0):
        clock = _SlewingClock()
        super().__init__(clock, desc.name)
        self.description = desc
        clock.robot = self
        parts = (clock, self.lifecycle, self.counters)
        self.head = MemoryHead(desc, *parts)
        self.arm = MemoryArm(desc, *parts)
        self.base = MemoryWheels(desc, *parts)
        self.playground = MemoryPlayground(desc, np.random.default_rng(seed))
        self.torque = False

    @classmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, **options) -> MemoryRobot:
        desc = configfile.load(RobotDescription, path or DEFAULT_CONFIG, "robot")
        return cls(desc, seed)

    def _advance(self, dt: float) -> None:
        self.head._advance(dt, self.torque)
        self.arm._advance(dt, self.torque)
        self.base._advance(dt)

    def _connect(self) -> None:
        pass

    def _enable(self) -> None:
        self.torque = True

    def _disable(self) -> None:
        self.torque = False

    def _close(self) -> None:
        pass
