"""The HAL devices of the serial robot: head and arm on the position chain, Dynamixel wheels, playgrounds."""

from __future__ import annotations

import logging
import math
import zlib
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from backends.serial.cameras import CameraSource
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import ServoBus, _signed
from backends.serial.dynamixel.calibration import ServoCalibration
from backends.serial.dynamixel.chain import PositionChain
from robot_hal import (
    Arm,
    Clock,
    DeviceFaultError,
    HalError,
    JointSpec,
    Lifecycle,
    Playground,
    Region,
    SafetyCounters,
    StereoCameraModel,
    StereoFrame,
    StereoHead,
    TactileReading,
    WheelBase,
    WheelOdometry,
)

log = logging.getLogger("backends.serial")

# A live camera is frozen when it returns one frame this many times in a row while the head turned
# more than this (rad).
FROZEN_CAPTURES = 5
FROZEN_TURN_RAD = 0.05


class SerialHead(StereoHead):
    def __init__(
        self,
        specs: Sequence[JointSpec],
        chain: PositionChain,
        cameras: CameraSource,
        camera_model: StereoCameraModel,
        clock: Clock,
        lifecycle: Lifecycle,
        counters: SafetyCounters,
    ):
        super().__init__(specs, clock, lifecycle, counters)
        self.chain = chain
        self.cameras = cameras
        self._model = camera_model
        # Per eye: (crc of its frame, the head when that frame first came, how many captures had it).
        self._same: dict[str, tuple[int, dict[str, float], int]] = {}

    @property
    def camera_model(self) -> StereoCameraModel:
        return self._model

    def _read_positions(self) -> dict[str, float]:
        return self.chain.positions(self.names)

    def _write_goals(self, goals: dict[str, float]) -> None:
        self.chain.write_goals(goals)

    def _capture(self) -> StereoFrame:
        """Both images with the head state read closest in time: one read before, one after the grab."""
        before = self.chain.state()
        images = self.cameras.grab({n: before.positions[n] for n in self.names})
        after = self.chain.state() if abs(before.stamp - images.stamp) > 1e-3 else before
        best = min((before, after), key=lambda s: abs(s.stamp - images.stamp))
        head = {n: best.positions[n] for n in self.names}
        self._watch_frozen({"left": images.left, "right": images.right}, head)
        return StereoFrame(images.left, images.right, images.stamp_left, images.stamp_right, head)

    def _watch_frozen(self, frames: dict[str, np.ndarray], head: dict[str, float]) -> None:
        """A live camera whose frame stays bit for bit the same while the head turns is frozen (a
        driver that keeps returning its last buffer): a device fault, not a scene that did not change.
        Each eye is watched on its own: one of two devices may freeze while the other runs."""
        if not self.cameras.live:
            return
        frozen = []
        for eye, image in frames.items():
            crc = zlib.crc32(image.tobytes())
            same = self._same.get(eye)
            if same is None or same[0] != crc:
                self._same[eye] = (crc, dict(head), 1)
                continue
            start, count = same[1], same[2] + 1
            self._same[eye] = (crc, start, count)
            turned = max(abs(head[n] - start[n]) for n in head)
            if count >= FROZEN_CAPTURES and turned > FROZEN_TURN_RAD:
                frozen.append((eye, count, turned))
        if frozen:
            _, count, turned = frozen[0]
            raise DeviceFaultError(self.cameras.describe(tuple(e for e, _, _ in frozen)),
                                   f"the same frame {count} times while the head turned {turned:.2f} rad: frozen "
                                   "(check the cable, and that no other program holds the camera)")


class SerialArm(Arm):
    def __init__(
        self,
        specs: Sequence[JointSpec],
        chain: PositionChain,
        touch_current: int,
        current_unit_a: float | None,
        clock: Clock,
        lifecycle: Lifecycle,
        counters: SafetyCounters,
    ):
        super().__init__(specs, clock, lifecycle, counters)
        self.chain = chain
        self.touch_current = touch_current
        self.current_unit_a = current_unit_a

    def _read_positions(self) -> dict[str, float]:
        return self.chain.positions(self.names)

    def _write_goals(self, goals: dict[str, float]) -> None:
        self.chain.write_goals(goals)

    def _set_effort(self, fractions: dict[str, float]) -> None:
        self.chain.set_effort(fractions)

    def _tactile(self) -> TactileReading:
        """Contact when the gripper servo's present current passes the threshold (it pushes on something).
        ``force`` is amperes on current-sensing models (XM430), load in percent on the XL430."""
        state = self.chain.state()
        raw = state.currents["gripper"]
        force = abs(raw) * self.current_unit_a if self.current_unit_a else abs(raw) * 0.1
        return TactileReading(abs(raw) >= self.touch_current, force, state.stamp)


class DynamixelWheels(WheelBase):
    """Two servos in velocity mode (TurtleBot3 style); odometry from their multi-turn present position.

    Their Bus Watchdog stops them when the host goes silent (a crashed process cannot run the HAL's
    deadman); after it fired, the next velocity command re-arms it.
    """

    def __init__(
        self,
        specs: Sequence[JointSpec],
        bus: ServoBus,
        calibrations: Mapping[str, ServoCalibration],
        watchdog_s: float,
        return_delay_us: int,
        clock: Clock,
        lifecycle: Lifecycle,
        counters: SafetyCounters,
        deadman_s: float,
    ):
        super().__init__(specs, clock, lifecycle, counters, deadman_s)
        self.bus = bus
        self.cal = dict(calibrations)
        self.ids = {n: c.id for n, c in self.cal.items()}
        self.watchdog_units = max(1, min(127, int(round(watchdog_s / 0.02))))
        self.return_delay_us = return_delay_us
        self._origin: dict[str, int] = {}
        self._last_contact = -math.inf
        self._maybe_tripped = False

    def _touch(self) -> None:
        """A transaction with the wheel servos: after a silence near the watchdog's time it may have fired
        (a read does not clear it), so the next velocity command checks it first."""
        now = self.clock.now()
        if now - self._last_contact > 0.8 * self.watchdog_units * 0.02:
            self._maybe_tripped = True
        self._last_contact = now

    def connect(self) -> None:
        for name, dxl_id in self.ids.items():
            self.bus.write(dxl_id, "torque_enable", 0, check_alert=False)
            self.bus.write(dxl_id, "return_delay_time", self.return_delay_us // 2)
            self.bus.write(dxl_id, "operating_mode", ct.VELOCITY)
            units = self.cal[name].rad_s_to_velocity(
                max(abs(self.specs[name].lower), abs(self.specs[name].upper)), ct.VELOCITY_UNIT_RPM
            )
            self.bus.write(dxl_id, "velocity_limit", abs(units) + 1)
            self.bus.write(dxl_id, "bus_watchdog", 0)
        self._origin = {n: t for n, (t, _) in self._read_raw().items()}

    def enable(self) -> None:
        for dxl_id in self.ids.values():
            self.bus.write(dxl_id, "goal_velocity", 0)
            self.bus.write(dxl_id, "torque_enable", 1)
            self.bus.write(dxl_id, "bus_watchdog", self.watchdog_units)
        self._touch()
        self._maybe_tripped = False  # just armed

    def torque_off(self) -> list[BaseException]:
        errors: list[BaseException] = []
        for dxl_id in self.ids.values():
            lost = dxl_id in self.bus.lost  # one try only, and no second error for it
            retries = 0 if lost else None
            try:
                # Clearing the watchdog first lets a servo whose watchdog fired accept the zero goal.
                self.bus.write(dxl_id, "bus_watchdog", 0, check_alert=False, retries=retries)
                self.bus.write(dxl_id, "goal_velocity", 0, check_alert=False, retries=retries)
            except BaseException as e:  # noqa: BLE001 - torque off must still be tried, even on Ctrl-C
                log.debug("wheel %d: zero velocity refused (%s)", dxl_id, e)
                if not isinstance(e, Exception):  # an interrupt is raised once all are limp
                    errors.append(e)
            try:
                self.bus.write(dxl_id, "torque_enable", 0, check_alert=False, retries=retries)
            except BaseException as e:  # noqa: BLE001 - the other wheel must still go limp
                log.error("torque off: %s", e)
                if not lost or not isinstance(e, Exception):
                    errors.append(e)
        return errors

    def _rearm_watchdog(self) -> None:
        """After a silence longer than the watchdog, it has fired: clear it (write 0) and set it again."""
        for dxl_id in self.ids.values():
            if self.bus.read(dxl_id, "bus_watchdog", check=False) == 0xFF:
                self.bus.write(dxl_id, "bus_watchdog", 0)
                self.bus.write(dxl_id, "bus_watchdog", self.watchdog_units)
                log.info("wheel servo %d: bus watchdog had fired; re-armed", dxl_id)

    def _write_velocities(self, velocities: dict[str, float]) -> None:
        self._touch()
        if self.lifecycle.state == "enabled" and any(velocities.values()) and self._maybe_tripped:
            self._rearm_watchdog()
            self._maybe_tripped = False
        values = {
            self.ids[n]: self.cal[n].rad_s_to_velocity(v, ct.VELOCITY_UNIT_RPM) for n, v in velocities.items()
        }
        self.bus.sync_write("goal_velocity", values)
        self._touch()

    def _read_raw(self) -> dict[str, tuple[int, int]]:
        replies = self.bus.sync_read(self.ids.values(), ct.BY_NAME["present_velocity"].address, 8)
        self._touch()
        out = {}
        for name, dxl_id in self.ids.items():
            data, error = replies[dxl_id]
            if error & ct.ERR_ALERT:
                raise self.bus.hardware_fault(dxl_id)
            out[name] = (
                _signed(int.from_bytes(data[4:8], "little"), 4),
                _signed(int.from_bytes(data[0:4], "little"), 4),
            )
        return out

    def _read_odometry(self) -> WheelOdometry:
        self._service()
        raw = self._read_raw()
        positions = {
            n: self.cal[n].sign * (t - self._origin.get(n, t)) * 2 * math.pi / ct.TICKS_PER_REV
            for n, (t, _) in raw.items()
        }
        velocities = {n: self.cal[n].velocity_to_rad_s(v, ct.VELOCITY_UNIT_RPM) for n, (_, v) in raw.items()}
        return WheelOdometry(positions, velocities, self.clock.now())


# How long the grasp reflex may take to close on a toy held between the fingers (s), and how long
# the squeeze builds up before the toy is let go (the sim's caretaker waits the same).
GRASP_REFLEX_S = 1.0
SETTLE_S = 0.1


class OperatorPlayground(Playground):
    """On the real robot a person is the caretaker: each action is a prompt, answered by ``prompt``
    (a callable that returns once the person confirms; the terminal one waits for Enter).

    While the person reaches in, the arm, head and wheels are held still (wheels stopped, joints
    commanded to where they are: torque on, no motion). ``place_in_gripper`` opens the hand first and
    closes it on the toy afterwards, as the simulated caretaker does, and raises HalError when the
    gripper did not feel the toy. Without a robot (no ``parts``) the requests are only prompted."""

    def __init__(self, regions: Mapping[str, Region], prompt: Callable[[str], None] | None = None,
                 parts=None):
        self.regions = dict(regions)
        self.prompt = prompt or (lambda text: log.warning("operator: %s", text))
        self.parts = parts  # the robot: .arm, .head, .base, .clock, .lifecycle

    def _hold_still(self) -> None:
        r = self.parts
        if r is None or r.lifecycle.state != "enabled":
            return
        r.base.stop()
        r.head.hold()
        r.arm.hold()

    def _ask(self, text: str) -> None:
        self._hold_still()
        self.prompt(text)

    def place_in_gripper(self) -> None:
        r = self.parts
        if r is None:
            self._ask("put one toy between the open fingers of the gripper")
            return
        r.lifecycle.require_enabled("playground.place_in_gripper")
        grip = r.arm.specs["gripper"]
        r.arm.move({"gripper": grip.upper}, timeout=2.0)
        self._ask("hold one toy between the open fingers of the gripper, then confirm: it closes on the toy")
        # The reflex: close (clamped and counted like any command) until touch, let the squeeze build up.
        if not r.arm.grasp_reflex(timeout=GRASP_REFLEX_S, settle=2 * SETTLE_S).contact:
            raise HalError("playground.place_in_gripper: the gripper did not close on the toy")

    def scatter(self, n: int, region: Region) -> int:
        self._ask(
            f"place {n} toy(s) on the floor {region.r_min:.2f}-{region.r_max:.2f} m in front of the robot, "
            f"bearing {region.bearing_min:+.2f} to {region.bearing_max:+.2f} rad (0 = straight ahead, + = left)"
        )
        return n

    def remove_toys(self) -> None:
        self._ask("take every toy away")

    def reset(self) -> None:
        self._ask("take every toy away and put the robot back at its start mark")
