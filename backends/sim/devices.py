"""The simulated devices: the HAL base classes do limits and lifecycle, these only touch PyBullet.

Head and arm joints are servo-like (POSITION_CONTROL with a torque limit and the spec's speed limit);
the gripper is one HAL joint driving both prismatic fingers; the front wheels are velocity-controlled.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from backends.sim.camera_noise import NoisyStereo
from backends.sim.cameras import StereoRenderer
from backends.sim.world import FINGER_JOINTS, WHEEL_JOINTS, World
from robot_hal import (
    Arm,
    JointSpec,
    SafetyCounters,
    StereoCameraModel,
    StereoFrame,
    StereoHead,
    TactileReading,
    WheelBase,
    WheelOdometry,
)
from robot_hal.devices import Lifecycle


class SimClock:
    """Simulated time: ``now()`` is physics steps times the timestep; ``sleep`` steps the physics and
    services the wheel deadman every control period, as a real control loop would."""

    def __init__(self, world: World):
        self.world = world
        self.base: WheelBase | None = None
        self._debt = 0.0  # requested but not yet stepped time (s), below one timestep
        self._period_steps = max(1, round(world.config.control_period / world.config.timestep))

    def now(self) -> float:
        return self.world.time

    def sleep(self, seconds: float) -> None:
        if seconds <= 0 or not self.world.connected:
            return
        dt = self.world.config.timestep
        self._debt += seconds
        n = round(self._debt / dt)
        self._debt -= n * dt
        while n > 0:
            chunk = min(n, self._period_steps - self.world.steps % self._period_steps)
            self.world.step(chunk)
            n -= chunk
            if self.world.steps % self._period_steps == 0 and self.base is not None:
                self.base.service()


class _TorqueLimit:
    """The motor force PyBullet gives each joint, as a fraction of the configured torque: the servo's
    torque limit of a compliant move. Setting it re-sends the joint's last goal at the new force."""

    _effort: dict[str, float]
    _goals: dict[str, float]
    _read_positions: Callable[[], dict[str, float]]
    _write_goals: Callable[[dict[str, float]], None]

    def _set_effort(self, fractions: dict[str, float]) -> None:
        self._effort.update(fractions)
        self._write_goals({n: self._goals[n] for n in fractions if n in self._goals})

    def torque_on(self) -> None:
        """Hold every joint where it is at full torque, as a servo does when its torque comes on."""
        self._effort.clear()
        self._write_goals(self._read_positions())


class SimHead(_TorqueLimit, StereoHead):
    def __init__(self, specs: Sequence[JointSpec], clock: SimClock, lifecycle: Lifecycle,
                 counters: SafetyCounters, world: World, model: StereoCameraModel):
        super().__init__(specs, clock, lifecycle, counters)
        self._effort, self._goals = {}, {}
        self.world = world
        self._model = model
        # The ideal pinhole images; the sensors add what a real camera adds (benchmarks time both).
        self.renderer = StereoRenderer(world, model, world.config.camera_near, world.config.camera_far)
        self.sensors = NoisyStereo(world, model)  # a checkpoint keeps its RNG (SimRobot.world_state)

    @property
    def camera_model(self) -> StereoCameraModel:
        return self._model

    def _read_positions(self) -> dict[str, float]:
        return {n: s[0] for n, s in zip(self.names, self.world.joint_states(self.names), strict=True)}

    def _write_goals(self, goals: dict[str, float]) -> None:
        force = self.world.config.head_torque
        for name, q in goals.items():
            self.world.servo(name, q, force * self._effort.get(name, 1.0), self.specs[name].max_velocity)
        self._goals.update(goals)

    def _capture(self) -> StereoFrame:
        # Both eyes see the same physics instant, the head's too: nothing moves while they render.
        head = self._read_positions()
        stamp = self.clock.now()
        left, right = self.sensors.apply(*self.renderer.render())
        return StereoFrame(left, right, stamp, stamp, head)

    def torque_off(self) -> None:
        self.world.limp(self.names)


class SimArm(_TorqueLimit, Arm):
    """Shoulder (yaw), elbow and wrist (pitch), and the gripper: HAL value in [lower, upper] maps
    linearly to each finger's opening in [0, finger_travel] (lower = closed)."""

    JOINTS = ("shoulder", "elbow", "wrist")

    def __init__(self, specs: Sequence[JointSpec], clock: SimClock, lifecycle: Lifecycle,
                 counters: SafetyCounters, world: World):
        super().__init__(specs, clock, lifecycle, counters)
        self._effort, self._goals = {}, {}
        self.world = world
        grip = self.specs["gripper"]
        self._metres_per_unit = world.config.finger_travel / grip.span
        self.control_period = world.config.control_period

    def gripper_to_finger(self, value: float) -> float:
        return (value - self.specs["gripper"].lower) * self._metres_per_unit

    def finger_to_gripper(self, opening: float) -> float:
        return self.specs["gripper"].lower + opening / self._metres_per_unit

    def _read_positions(self) -> dict[str, float]:
        states = self.world.joint_states(self.JOINTS + FINGER_JOINTS)
        out = {n: s[0] for n, s in zip(self.JOINTS, states[:3], strict=True)}
        out["gripper"] = self.finger_to_gripper((states[3][0] + states[4][0]) / 2)
        return out

    def _write_goals(self, goals: dict[str, float]) -> None:
        cfg = self.world.config
        for name, q in goals.items():
            spec = self.specs[name]
            effort = self._effort.get(name, 1.0)
            if name == "gripper":
                opening = self.gripper_to_finger(q)
                speed = spec.max_velocity * self._metres_per_unit
                for finger in FINGER_JOINTS:
                    self.world.servo(finger, opening, cfg.gripper_force * effort, speed)
            else:
                self.world.servo(name, q, cfg.arm_torque * effort, spec.max_velocity)
        self._goals.update(goals)

    def _tactile(self) -> TactileReading:
        left, right = self.world.finger_contacts()
        both = set(left) & set(right)
        force = sum(left.values()) + sum(right.values())
        return TactileReading(bool(both), float(force), self.clock.now())

    def torque_off(self) -> None:
        self.world.limp(self.JOINTS + FINGER_JOINTS)


class SimWheels(WheelBase):
    """m1 = front left, m2 = front right; positive velocity drives the robot forward."""

    def __init__(self, specs: Sequence[JointSpec], clock: SimClock, lifecycle: Lifecycle,
                 counters: SafetyCounters, world: World, deadman_s: float):
        super().__init__(specs, clock, lifecycle, counters, deadman_s=deadman_s)
        self.world = world
        self._urdf = tuple(WHEEL_JOINTS[n] for n in self.names)

    def _write_velocities(self, velocities: dict[str, float]) -> None:
        force = self.world.config.wheel_torque
        for name, v in velocities.items():
            self.world.spin(WHEEL_JOINTS[name], v, force)

    def _read_odometry(self) -> WheelOdometry:
        states = self.world.joint_states(self._urdf)
        return WheelOdometry({n: s[0] for n, s in zip(self.names, states, strict=True)},
                             {n: s[1] for n, s in zip(self.names, states, strict=True)}, self.clock.now())

    def torque_off(self) -> None:
        self.world.limp(self._urdf)
