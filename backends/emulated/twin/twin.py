"""The digital twin: the emulated servos' joint state played in a PyBullet world, and the physics fed back.

Truth comes from the emulator, not from what the backend read: a real camera sees where the joints
really are, so the twin poses its robot from the emulated servos' own positions (``EmulatedServo``),
at the emulator's time, and the backend's reads (with their delays and lost packets) stay an
independent measurement, as on the real robot.

Coupling: a ticker thread, every few milliseconds of wall time, and whatever is about to look at the
world (``TwinWorldView``, the cameras, the backend before it reads the servos: ``catch_up``) first,
brings the physics from the last sync to now (the emulator itself never waits for it): each
joint servoed toward the emulated servo's position (interpolated over the interval, with its
velocity fed forward) at the sim's torque limits; the wheels turn at the wheel servos' present
velocity and the chassis moves over the floor by the physics (backends/sim's wheel model), so the
base pose is integrated from those velocities. Then, where the physics could not follow (the
fingers closed on a toy, the hand pressed on the floor, the arm met the chassis), the emulated servo
is blocked at the physics' position (a one-sided obstacle: it can still back away) and pushes,
which raises its present current; the gripper's present current is then the squeeze the physics
measures on the fingers (``CURRENT_PER_NEWTON``), so touch sensing works as on the real robot. A
blocked servo commanded back the free way is released.

Torque off: the joints are held where the servos are (the gearboxes do not back-drive), the wheels
braked. Not modelled: back-driving, wheel slip fed back into the wheel servos' encoders (odometry
is the servo's; the chassis goes where the physics takes it, as a real robot's does).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from backends.emulated.dynamixel import DxlBusEmulator, EmulatedServo
from backends.serial.dynamixel import tables as ct
from backends.sim._pybullet import p
from backends.sim.config import SimConfig
from backends.sim.world import FINGER_JOINTS, WHEEL_JOINTS, World
from robot_hal import ARM_JOINTS, HEAD_JOINTS, HalConnectionError, RobotDescription

log = logging.getLogger("backends.emulated.twin")

# The physics lagging the emulated servo by more than this (rad; gripper: HAL units) means blocked.
BLOCK_LAG = 0.05
# Present current of the gripper servo per newton of finger squeeze (raw units): at the sim's 10 N
# per finger a firm grasp reads ~300 units (0.8 A on an XM430), twice the usual touch threshold.
CURRENT_PER_NEWTON = 15.0
# The squeeze is low-passed over this time constant (s), as a servo's current reading is: contacts
# in the physics flicker from step to step.
SQUEEZE_TAU_S = 0.05
# The physics may lag the emulator's time by at most this much (s); beyond it the excess is dropped
# (counted in ``dropped_s``: the host cannot keep up with the time scale), so the camera never shows
# a stale scene. A scene at rest is not stepped at all (see ``_at_rest``).
MAX_LAG_S = 0.5
# The ticker steps at most this much physics (s) per hold of its lock, then lets the other threads
# run (the emulator answering the bus needs the interpreter too).
TICK_CHUNK_S = 0.05
# Between chunks the ticker sleeps this long (wall s): it follows the servos closely while the host
# is busy elsewhere (waiting on the bus, learning), and never hogs the interpreter.
TICK_WALL_S = 0.002
# At rest: every servo still where it was, and nothing in the world moving faster than this (m/s, rad/s).
REST_SPEED = 2e-3
# After the caretaker changed the world, it is stepped at least this long (s) before it may rest.
WAKE_S = 0.25
# PyBullet position-servo gains while following a servo (velocity fed forward).
FOLLOW_POSITION_GAIN = 0.5
FOLLOW_VELOCITY_GAIN = 1.0


@dataclass
class _Joint:
    name: str  # HAL joint name
    dxl_id: int
    sign: int
    zero_ticks: int
    servo: EmulatedServo | None = None
    last: float = 0.0  # HAL value at the last sync
    blocked: int = 0  # 0 free, +1 / -1: cannot move further in +/- HAL direction

    def value(self) -> float:
        """The servo's position now, in HAL units (rad)."""
        s = self.servo
        ticks = s.position + s.get("homing_offset")
        return self.sign * (ticks - self.zero_ticks) * 2 * math.pi / ct.TICKS_PER_REV

    def goal(self) -> float:
        return self.sign * (self.servo.get("goal_position") - self.zero_ticks) * 2 * math.pi / ct.TICKS_PER_REV

    def to_ticks(self, value: float) -> float:
        """Internal servo position (before the homing offset) of a HAL value."""
        return self.zero_ticks + self.sign * value * ct.TICKS_PER_REV / (2 * math.pi) - self.servo.get(
            "homing_offset"
        )


class DigitalTwin:
    """One PyBullet world coupled to one servo emulator. ``calibration``: HAL joint name -> object with
    ``id``, ``sign``, ``zero_ticks`` (backends.serial's ServoCalibration) for the head, arm and, when they
    are servos, the wheels."""

    def __init__(self, description: RobotDescription, config: SimConfig, calibration: Mapping, seed: int = 0,
                 realtime: bool = True, gui: bool = False):
        # realtime: the emulator's clock runs with the wall (ScaledClock), so a ticker thread follows it
        # and a physics that cannot keep up drops time. Otherwise (HostClock) time moves only when the
        # host acts, and the physics is stepped all the way, on the host's thread, before anything
        # looks at the world: the same calls give the same world however busy the machine is.
        self.realtime = realtime
        self.description = description
        self.config = config
        self.world = World(description, config, seed=seed, gui=gui)  # gui: the PyBullet window (--gui)
        self.joints = {
            n: _Joint(n, c.id, c.sign, c.zero_ticks) for n, c in calibration.items() if n in HEAD_JOINTS + ARM_JOINTS
        }
        self.wheels = {n: _Joint(n, c.id, c.sign, c.zero_ticks) for n, c in calibration.items() if n in WHEEL_JOINTS}
        self.emulator: DxlBusEmulator | None = None
        self.t: float | None = None  # emulator time the physics has reached
        grip = description.arm["gripper"]
        self._finger_per_unit = config.finger_travel / grip.span
        self._grip_lower = grip.lower
        self.blocks = 0  # how often a servo was blocked by the physics (for tests and the report)
        self.steps = 0  # physics steps taken
        self.rested_s = 0.0  # emulated time skipped because the scene was at rest
        self.dropped_s = 0.0  # emulated time the physics could not keep up with
        self._awake_until = -math.inf
        self._warned = False
        self._squeeze_n = 0.0  # filtered finger squeeze (N)
        self._ticking = False
        self._ticker: threading.Thread | None = None
        self.error: BaseException | None = None  # what stopped the ticker, if anything did
        # Guards the physics. Taken before the emulator's lock (never the other way round), and the
        # emulator never waits for it: replies are not held up by stepping or rendering.
        self.lock = threading.RLock()

    # -- lifecycle -------------------------------------------------------------------------------
    def attach(self, emulator: DxlBusEmulator) -> None:
        """Build the world with the joints where the emulated servos are, and start following them."""
        with self.lock, emulator.lock:
            self.emulator = emulator
            self.error = None
            for j in (*self.joints.values(), *self.wheels.values()):
                j.servo = emulator.servo(j.dxl_id)
            if not self.world.connected:
                self.world.connect()
            now = emulator.clock()
            for j in self.joints.values():
                j.servo.advance(now)
                j.last = j.value()
                self._reset(j.name, j.last)
            self.t = now
        if not self.realtime:
            return
        self._ticking = True
        self._ticker = threading.Thread(target=self._tick, name="twin-ticker", daemon=True)
        self._ticker.start()

    def _tick(self) -> None:
        """Keep stepping the physics up to the emulator's time, a few milliseconds of wall apart."""
        try:
            while self._ticking:
                with self.lock:
                    if not self._ticking:
                        return
                    self.sync(self.now(), max_s=TICK_CHUNK_S)
                # Always pause: answering the bus matters more than keeping the physics current.
                time.sleep(TICK_WALL_S)
        except Exception as e:  # noqa: BLE001 - a dead twin must say why, not freeze the scene silently
            self.error = e
            log.exception("digital twin stopped")

    def detach(self) -> None:
        self._ticking = False
        if self._ticker is not None:
            self._ticker.join(timeout=2.0)
            self._ticker = None
        with self.lock:
            self.world.close()
            self.t = None

    def now(self) -> float:
        if self.error is not None:
            raise HalConnectionError(f"digital twin: stopped ({self.error})")
        return self.emulator.clock()

    # -- the coupling ----------------------------------------------------------------------------
    def sync(self, now: float, max_s: float | None = None) -> None:
        """Bring the physics to emulator time ``now`` (at most ``max_s`` of it this call) and feed it
        back (call with ``lock`` held). The servos' path since the last sync is taken as straight."""
        if self.t is None or not self.world.connected or now <= self.t:
            return
        dt = self.config.timestep
        if self.realtime and now - self.t > MAX_LAG_S:
            self.dropped_s += now - self.t - MAX_LAG_S
            self.t = now - MAX_LAG_S
            if not self._warned and self.dropped_s > 1.0 and self.dropped_s > 0.02 * self.steps * dt:
                self._warned = True
                log.warning("digital twin: the physics fell %.1f s behind the emulated servos (the host is "
                            "too slow for this time scale); lower emulator.time_scale", self.dropped_s)
        target = now if max_s is None else min(now, self.t + max_s)
        n = int((target - self.t) / dt)
        if n <= 0:
            return
        with self.emulator.lock:
            for j in (*self.joints.values(), *self.wheels.values()):
                j.servo.advance(now)
            start = {name: j.last for name, j in self.joints.items()}
            at_now = {name: j.value() for name, j in self.joints.items()}
        if self._at_rest(start, at_now):
            self.rested_s += now - self.t
            self.t = now
            return
        target = self.t + n * dt
        frac = (target - self.t) / (now - self.t)
        end = {name: start[name] + (at_now[name] - start[name]) * frac for name in start}
        now = target
        self.steps += n
        self._drive_wheels()
        squeeze = 0.0
        for k in range(1, n + 1):
            frac = k / n
            self._servo_joints({name: start[name] + (end[name] - start[name]) * frac for name in start},
                               {name: (end[name] - start[name]) / (n * dt) for name in start})
            self.world.step()
            squeeze += self._squeeze()
        alpha = min(1.0, n * dt / SQUEEZE_TAU_S)
        self._squeeze_n += alpha * (squeeze / n - self._squeeze_n)
        self.t = now
        with self.emulator.lock:
            self._feed_back(end, self._squeeze_n, now)

    def catch_up(self) -> None:
        """Bring the physics to now, from the caller's thread (the backend, before it reads the servos)."""
        if self.t is None:
            return
        with self.lock:
            self.sync(self.now())

    def wake(self) -> None:
        """Something outside the servos changed the world (a toy placed): step it for a while."""
        if self.t is not None:
            self._awake_until = self.t + WAKE_S

    def _at_rest(self, start: dict[str, float], end: dict[str, float]) -> bool:
        """Nothing would change if stepped: no servo moved or moves, no wheel turns, no body moves."""
        if self.t < self._awake_until:
            return False
        if any(start[n] != end[n] or j.servo.velocity for n, j in self.joints.items()):
            return False
        if any(j.servo.velocity for j in self.wheels.values()):
            return False
        world, cid = self.world, self.world.client
        for body in (world.robot, *world.toys):
            lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
            if max(map(abs, lin)) > REST_SPEED or max(map(abs, ang)) > REST_SPEED:
                return False
        states = p.getJointStates(world.robot, range(p.getNumJoints(world.robot, physicsClientId=cid)),
                                  physicsClientId=cid)
        return all(abs(s[1]) <= REST_SPEED for s in states)

    def _reset(self, name: str, value: float) -> None:
        if name == "gripper":
            for finger in FINGER_JOINTS:
                self.world.reset_joint(finger, self._opening(value))
        else:
            self.world.reset_joint(name, value)

    def _opening(self, gripper: float) -> float:
        return max(0.0, (gripper - self._grip_lower) * self._finger_per_unit)

    def _servo_joints(self, targets: dict[str, float], velocities: dict[str, float]) -> None:
        cfg, world = self.config, self.world
        ids, pos, vel, forces, kp, kd = [], [], [], [], [], []
        for name, j in self.joints.items():
            torque = cfg.head_torque if name in HEAD_JOINTS else cfg.arm_torque
            # Goal PWM caps the servo's output (a compliant move): the twin's motor gets as much less.
            effort = min(1.0, max(0.0, j.servo.get("goal_pwm") / max(1, j.servo.get("pwm_limit"))))
            target, speed = targets[name], velocities[name]
            if j.blocked:
                target, speed = j.goal(), 0.0  # pushing toward its goal at the stall torque
            if name == "gripper":
                for finger in FINGER_JOINTS:
                    ids.append(world.joint[finger])
                    pos.append(self._opening(target))
                    vel.append(speed * self._finger_per_unit)
                    forces.append(cfg.gripper_force * effort)
                    kp.append(FOLLOW_POSITION_GAIN)
                    kd.append(FOLLOW_VELOCITY_GAIN)
            else:
                ids.append(world.joint[name])
                pos.append(target)
                vel.append(speed)
                forces.append(torque * effort)
                kp.append(FOLLOW_POSITION_GAIN)
                kd.append(FOLLOW_VELOCITY_GAIN)
        p.setJointMotorControlArray(world.robot, ids, p.POSITION_CONTROL, targetPositions=pos,
                                    targetVelocities=vel, forces=forces, positionGains=kp, velocityGains=kd,
                                    physicsClientId=world.client)

    def _drive_wheels(self) -> None:
        for name, j in self.wheels.items():
            units = j.servo.get("present_velocity")
            rad_s = j.sign * units * ct.VELOCITY_UNIT_RPM * 2 * math.pi / 60.0
            self.world.spin(WHEEL_JOINTS[name], rad_s, self.config.wheel_torque)

    def _squeeze(self) -> float:
        """Normal force (N) on the finger pads from anything they touch, averaged over both fingers."""
        total = 0.0
        for finger in FINGER_JOINTS:
            for c in p.getContactPoints(bodyA=self.world.robot, linkIndexA=self.world.joint[finger],
                                        physicsClientId=self.world.client):
                if c[2] != self.world.robot:
                    total += c[9]
        return total

    def physical(self) -> dict[str, float]:
        """Each joint's position in the physics, HAL units."""
        names = tuple(n for n in self.joints if n != "gripper")
        states = self.world.joint_states(names + FINGER_JOINTS)
        out = {n: s[0] for n, s in zip(names, states, strict=False)}
        if "gripper" in self.joints:
            opening = (states[-2][0] + states[-1][0]) / 2
            out["gripper"] = self._grip_lower + opening / self._finger_per_unit
        return out

    def _feed_back(self, emulated: dict[str, float], squeeze: float, now: float) -> None:
        """Block the servos the physics stopped; release those commanded back the free way."""
        physical = self.physical()
        emu = self.emulator
        for name, j in self.joints.items():
            q = physical[name]
            if not j.servo.torque_enabled:
                if j.blocked:
                    self._release(j, now)
                j.last = emulated[name]
                continue
            goal = j.goal()
            load = None
            if name == "gripper":
                load = int(round(CURRENT_PER_NEWTON * squeeze))
            if j.blocked:
                if (goal - q) * j.blocked <= BLOCK_LAG / 2:
                    log.debug("twin: %s released at %.3f (goal %.3f)", name, q, goal)
                    self._release(j, now)  # commanded back the free way, or the obstacle gave way
                    j.last = q
                    continue
                emu.block(j.dxl_id, j.to_ticks(q), side=self._tick_side(j, j.blocked), load=load, now=now)
                j.last = q
                continue
            lag = emulated[name] - q
            if abs(lag) > BLOCK_LAG and (goal - q) * lag > 0:
                j.blocked = 1 if lag > 0 else -1
                self.blocks += 1
                emu.block(j.dxl_id, j.to_ticks(q), side=self._tick_side(j, j.blocked), load=load, now=now)
                log.debug("twin: %s blocked at %.3f (servo at %.3f)", name, q, emulated[name])
                j.last = q
            else:
                j.last = emulated[name]

    @staticmethod
    def _tick_side(j: _Joint, hal_side: int) -> int:
        return hal_side * j.sign

    def _release(self, j: _Joint, now: float) -> None:
        j.blocked = 0
        self.emulator.block(j.dxl_id, None, now=now)

    # -- inspection ------------------------------------------------------------------------------
    def gripper_squeeze(self) -> float:
        with self.lock:
            self.sync(self.now())
            return self._squeeze()

    def joint_error(self) -> dict[str, float]:
        """Emulated minus physical position of each joint (rad), for tests."""
        with self.lock:
            self.sync(self.now())
            physical = self.physical()
            return {n: j.value() - physical[n] for n, j in self.joints.items()}

    def base_pose(self) -> np.ndarray:
        with self.lock:
            self.sync(self.now())
            return np.array(self.world.base_pose())


class TwinWorldView:
    """The twin's World for its users (the caretaker, the oracle): each method call takes the twin's
    lock and first brings the physics to now, so what a caller does happens at the instant it does it.
    Plain attributes (config, rng, toys) are passed through."""

    def __init__(self, twin: DigitalTwin):
        self._twin = twin

    def __getattr__(self, name: str):
        attr = getattr(self._twin.world, name)
        if not callable(attr):
            return attr
        twin = self._twin

        def locked(*args, **kwargs):
            with twin.lock:
                twin.sync(twin.now())
                try:
                    return attr(*args, **kwargs)
                finally:
                    twin.wake()

        return locked
