"""The position servos of head and arm as one chain: one sync read and one sync write per control cycle.

``state()`` is one GroupSyncRead of present current, velocity and position (addresses 126-135) of all
six servos, reused while it is younger than ``read_cache_s`` (a few milliseconds, in which no servo
moves noticeably), so the HAL's read-then-command, and head and arm commanded one after the other,
cost one read. ``write_goals`` sends one GroupSyncWrite of goal positions; inside
``with chain.cycle():`` the goals of head and arm are collected and sent together at the end and the
read is shared however long the cycle takes, so a whole cycle is one sync read plus one sync write.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

from backends.serial.config import SerialConfig
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import ServoBus, _signed
from backends.serial.dynamixel.calibration import ServoCalibration
from robot_hal import Clock, DeviceFaultError, HalConnectionError, JointSpec

log = logging.getLogger("backends.serial")

STATE_ADDRESS = ct.BY_NAME["present_current"].address  # 126: current(2) velocity(4) position(4)
STATE_LENGTH = 10
# How far (ticks, 45 degrees on a 4096-tick servo) outside its position limits a reading is taken for
# a corrupt packet rather than a servo pushed past its limit.
IMPLAUSIBLE_TICKS = 512


@dataclass(frozen=True)
class ChainState:
    positions: dict[str, float]  # rad
    currents: dict[str, int]  # raw present current (or load) units
    stamp: float  # clock time of the read (midpoint of request and last reply)


class PositionChain:
    def __init__(
        self,
        bus: ServoBus,
        config: SerialConfig,
        calibrations: Mapping[str, ServoCalibration],
        specs: Mapping[str, JointSpec],
        clock: Clock,
        on_read: Callable[[], None] | None = None,
    ):
        self.bus = bus
        self.config = config
        self.cal = dict(calibrations)
        self.specs = dict(specs)
        self.clock = clock
        self.on_read = on_read
        self.ids = {name: cal.id for name, cal in self.cal.items()}
        self._cache: ChainState | None = None
        self._in_cycle = 0
        self._staged: dict[str, float] = {}
        self.pwm_limit: dict[str, int] = {}  # PWM Limit(36) of each servo, read at configure
        self.reads = 0
        self.writes = 0

    # -- connect / enable ------------------------------------------------------------------------
    def configure(self) -> None:
        """With torque off: return delay, position mode, position and velocity limits, no watchdog."""
        for name, cal in self.cal.items():
            dxl_id = cal.id
            self.bus.write(dxl_id, "torque_enable", 0, check_alert=False)
            self.bus.write(dxl_id, "return_delay_time", self.config.return_delay_us // 2)
            self.bus.write(dxl_id, "operating_mode", ct.POSITION)
            self.bus.write(dxl_id, "min_position_limit", cal.min_ticks)
            self.bus.write(dxl_id, "max_position_limit", cal.max_ticks)
            units = self._velocity_units(self.specs[name].max_velocity)
            self.bus.write(dxl_id, "velocity_limit", units)
            self.bus.write(dxl_id, "bus_watchdog", 0)
            if self.config.use_profile_velocity:
                self.bus.write(dxl_id, "profile_velocity", units)
            # Full output: a run stopped inside a compliant move may have left Goal PWM low.
            self.pwm_limit[name] = self.bus.read(dxl_id, "pwm_limit")
            self.bus.write(dxl_id, "goal_pwm", self.pwm_limit[name])

    def set_effort(self, fractions: Mapping[str, float]) -> None:
        """Limit the servos' output to a fraction of their PWM Limit(36). In position mode Goal PWM(100)
        caps the motor's PWM, so a servo stalls against a load it would otherwise push through (the
        XL430 has no current-based position mode; this works on both models)."""
        values = {self.ids[n]: max(1, int(round(f * self.pwm_limit[n]))) for n, f in fractions.items()}
        self.bus.sync_write("goal_pwm", values)

    @staticmethod
    def _velocity_units(rad_s: float) -> int:
        return max(1, int(math.ceil(rad_s * 60.0 / (2 * math.pi) / ct.VELOCITY_UNIT_RPM)))

    def enable(self) -> None:
        """Goal = present first, so torque on does not jump, then torque on, servo by servo."""
        self._cache = None
        state = self.state()
        self._send({n: state.positions[n] for n in self.cal}, clamp_to_servo=True)
        for cal in self.cal.values():
            self.bus.write(cal.id, "torque_enable", 1)

    def torque_off(self) -> list[BaseException]:
        """Torque off on every servo that still answers; returns the errors instead of stopping at one."""
        errors: list[BaseException] = []
        self._staged.clear()
        for cal in self.cal.values():
            # A servo that stopped answering gets one try (it may be back), and no second error.
            lost = cal.id in self.bus.lost
            try:
                self.bus.write(cal.id, "torque_enable", 0, check_alert=False, retries=0 if lost else None)
            except BaseException as e:  # noqa: BLE001 - the other servos must still go limp, even on Ctrl-C
                log.error("torque off: %s", e)
                if not lost or not isinstance(e, Exception):  # an interrupt is never dropped
                    errors.append(e)
        self._cache = None
        return errors

    # -- the control cycle -----------------------------------------------------------------------
    @contextmanager
    def cycle(self) -> Iterator[None]:
        """Share one read (taken afresh when the cycle starts) and one goal write among everything inside.
        The goals go out when the cycle ends normally; a cycle that raised sends nothing."""
        outermost = not self._in_cycle
        if outermost:
            self._cache = None
        self._in_cycle += 1
        try:
            yield
        except BaseException:
            if outermost:
                self._staged = {}
            raise
        finally:
            self._in_cycle -= 1
        if outermost:
            staged, self._staged = self._staged, {}
            if staged:
                self._send(staged)

    def state(self) -> ChainState:
        cache = self._cache
        if cache is not None and (
            self._in_cycle or self.clock.now() - cache.stamp <= self.config.read_cache_s
        ):
            return cache
        for attempt in range(self.bus.retries + 1):
            if attempt:
                self.bus.counters.retries += 1
            t0 = self.clock.now()
            replies = self.bus.sync_read(self.ids.values(), STATE_ADDRESS, STATE_LENGTH)
            t1 = self.clock.now()
            self.reads += 1
            ticks = {name: _signed(int.from_bytes(replies[i][0][6:10], "little"), 4) for name, i in self.ids.items()}
            # A servo in position mode stays within its limits; a reading far outside them is a
            # corrupt status packet that passed its CRC (1 in 65,536 bad ones does), read again.
            wild = [n for n, t in ticks.items() if not self.cal[n].min_ticks - IMPLAUSIBLE_TICKS <= t
                    <= self.cal[n].max_ticks + IMPLAUSIBLE_TICKS]
            if not wild:
                break
        else:
            n = wild[0]
            raise HalConnectionError(
                f"{self.bus.describe(self.ids[n])}: present position {ticks[n]} ticks, far outside its limits "
                f"[{self.cal[n].min_ticks}, {self.cal[n].max_ticks}], in {self.bus.retries + 1} reads in a row")
        positions, currents = {}, {}
        for name, dxl_id in self.ids.items():
            data, error = replies[dxl_id]
            if error & ct.ERR_ALERT:
                raise self.bus.hardware_fault(dxl_id)
            currents[name] = _signed(int.from_bytes(data[0:2], "little"), 2)
            positions[name] = self.cal[name].to_radians(ticks[name])
        self._cache = ChainState(positions, currents, (t0 + t1) / 2)
        if self.on_read is not None:
            self.on_read()
        return self._cache

    def positions(self, names: tuple[str, ...]) -> dict[str, float]:
        state = self.state()
        return {n: state.positions[n] for n in names}

    def write_goals(self, goals: Mapping[str, float]) -> None:
        if self._in_cycle:
            self._staged.update(goals)
        else:
            self._send(goals)

    def _send(self, goals: Mapping[str, float], clamp_to_servo: bool = False) -> None:
        values = {}
        for name, rad in goals.items():
            cal = self.cal[name]
            ticks = cal.to_ticks(rad)
            if not cal.min_ticks <= ticks <= cal.max_ticks:
                if not clamp_to_servo:
                    # The HAL checked the joint limits, so this is a calibration that disagrees with them.
                    raise DeviceFaultError(
                        self.bus.describe(cal.id),
                        f"goal {rad:.3f} rad = {ticks} ticks outside the servo limits "
                        f"[{cal.min_ticks}, {cal.max_ticks}]: check the calibration",
                    )
                ticks = min(max(ticks, cal.min_ticks), cal.max_ticks)
            values[cal.id] = ticks
        if self.bus.lost & set(values):
            lost = sorted(self.bus.lost & set(values))[0]
            raise HalConnectionError(f"{self.bus.describe(lost)} on {self.bus.port_name}: not answering")
        self.bus.sync_write("goal_position", values)
        self.writes += 1
