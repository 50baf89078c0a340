"""One emulated X-series servo: its control table and its motion on the emulator's clock.

Motion is advanced lazily to the time of each packet (``advance(now)``), so the servo moves in real
time without a thread of its own. Position mode moves toward the goal at the profile velocity (the
no-load speed when it is 0); velocity mode turns at the goal velocity with the position integrating
(multi-turn). A blocked servo (a gripper closed on a toy) stops at the obstacle and its present current
rises with the remaining position error, up to the current limit, which is how touch is sensed. An
obstacle may be one-sided (it stops motion only in one direction: a gripper closed on a toy can
still open), and the world may impose the present current (the digital twin sets it from the
contact forces its physics measures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from backends.emulated.dynamixel.factory import defaults
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.tables import ERR_ACCESS, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_DATA_RANGE

WATCHDOG_UNIT_S = 0.02
WATCHDOG_TRIPPED = 0xFF  # reads as -1: goal values are refused until the host writes 0
# Present current while a blocked servo pushes: units per tick of position error (saturates at the limit).
STALL_CURRENT_PER_TICK = 6.0
MOVING_CURRENT = 40  # units while moving freely
HOLDING_CURRENT = 4


@dataclass(frozen=True)
class ServoSpec:
    """What an emulated servo is at power-on."""

    dxl_id: int
    model: int = 1020
    baud_code: int = 3
    firmware: int = 46
    position: int = 2048  # ticks at power-on
    voltage: float = 12.0  # volts
    temperature: int = 30  # deg C


class EmulatedServo:
    def __init__(self, spec: ServoSpec, now: float):
        if spec.model not in ct.MODELS:
            raise ValueError(
                f"emulator: servo {spec.dxl_id}: unknown model {spec.model} "
                f"(known: {', '.join(map(str, ct.MODELS))})"
            )
        self.spec = spec
        self.model = ct.MODELS[spec.model]
        self.memory = bytearray(ct.TABLE_SIZE)
        for name, value in defaults(self.model, spec.dxl_id, spec.baud_code, spec.firmware).items():
            self.store(name, value)
        self.position = float(spec.position)  # ticks, continuous, before the homing offset
        self.velocity = 0.0  # ticks/s
        self.voltage = spec.voltage
        self.temperature = spec.temperature
        self.obstacle: float | None = None  # ticks: the servo cannot pass this position
        # +1: the obstacle stops motion toward higher ticks only, -1: toward lower ticks, 0: both ways.
        self.obstacle_side = 0
        self.load: int | None = None  # present current imposed by the world while blocked (raw units)
        self.unplugged = False
        self.registered: tuple[int, bytes] | None = None
        self.t = now
        self.last_contact = now
        self.advance(now)

    # -- control table ---------------------------------------------------------------------------
    def store(self, name: str, value: int) -> None:
        """Set a control-table value directly, bypassing access rules (the emulator and fault injection)."""
        f = ct.BY_NAME[name]
        mask = (1 << (8 * f.size)) - 1
        self.memory[f.address : f.address + f.size] = (int(value) & mask).to_bytes(f.size, "little")

    def get(self, name: str) -> int:
        f = ct.BY_NAME[name]
        return int.from_bytes(self.memory[f.address : f.address + f.size], "little", signed=f.signed)

    @property
    def dxl_id(self) -> int:
        return self.get("id")

    @property
    def torque_enabled(self) -> bool:
        return self.get("torque_enable") == 1

    @property
    def mode(self) -> int:
        return self.get("operating_mode")

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status")

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error number, data) of a read; data is empty on error."""
        if length == 0 or address + length > ct.TABLE_SIZE:
            return ERR_ACCESS, b""
        return 0, bytes(self.memory[address : address + length])

    def write(self, address: int, data: bytes, now: float) -> int:
        """Apply a write; returns an error number (0 = done). Nothing is written when it fails."""
        if not data:
            return ERR_DATA_LENGTH
        end = address + len(data)
        touched = [f for f in ct.FIELDS if f.address < end and address < f.address + f.size]
        covered = sum(min(end, f.address + f.size) - max(address, f.address) for f in touched)
        if covered != len(data) or any(f.address < address or f.address + f.size > end for f in touched):
            return ERR_ACCESS  # undefined addresses, or half of a multi-byte field
        if any(not f.writable for f in touched):
            return ERR_ACCESS
        if address < ct.EEPROM_END and self.torque_enabled:
            return ERR_ACCESS  # EEPROM is locked while torque is on
        self.advance(now)
        values = {
            f.name: int.from_bytes(
                data[f.address - address : f.address - address + f.size], "little", signed=f.signed
            )
            for f in touched
        }
        error = self._check(values)
        if error:
            return error
        for name, value in values.items():
            self.store(name, value)
        self._after_write(values)
        return 0

    def _check(self, values: dict[str, int]) -> int:
        if "operating_mode" in values and values["operating_mode"] not in self.model.operating_modes:
            return ERR_DATA_RANGE
        if "baud_rate" in values and values["baud_rate"] not in ct.BAUD_RATES:
            return ERR_DATA_RANGE
        if "id" in values and not 0 <= values["id"] <= 252:
            return ERR_DATA_RANGE
        if "torque_enable" in values and values["torque_enable"] not in (0, 1):
            return ERR_DATA_RANGE
        if "bus_watchdog" in values and not 0 <= values["bus_watchdog"] <= 127:
            return ERR_DATA_RANGE
        goals = {"goal_position", "goal_velocity", "goal_current", "goal_pwm"} & set(values)
        if goals and self.get("bus_watchdog") == WATCHDOG_TRIPPED:
            return ERR_DATA_RANGE  # the watchdog fired: goals are refused until it is cleared
        if "goal_position" in values and self.mode == ct.POSITION:
            lo, hi = self.get("min_position_limit"), self.get("max_position_limit")
            if not lo <= values["goal_position"] <= hi:
                return ERR_DATA_LIMIT
        if "goal_velocity" in values and abs(values["goal_velocity"]) > self.get("velocity_limit"):
            return ERR_DATA_LIMIT
        return 0

    def _after_write(self, values: dict[str, int]) -> None:
        if values.get("torque_enable") == 1 and self.hardware_error & self.get("shutdown"):
            self.store("torque_enable", 0)  # a shut-down servo refuses torque until rebooted
        if "operating_mode" in values:
            self.velocity = 0.0

    # -- faults and world ------------------------------------------------------------------------
    def set_hardware_error(self, bits: int, now: float) -> None:
        """A fault the servo detected; faults covered by the shutdown setting turn torque off."""
        self.advance(now)
        self.store("hardware_error_status", self.hardware_error | bits)
        if bits & self.get("shutdown"):
            self.store("torque_enable", 0)
            self.velocity = 0.0

    def reboot(self, now: float) -> None:
        """Power cycle: RAM back to defaults (EEPROM kept), errors cleared, torque off."""
        self.advance(now)
        factory = defaults(self.model, self.dxl_id, self.get("baud_rate"), self.spec.firmware)
        for f in ct.FIELDS:
            if f.address >= ct.EEPROM_END:
                self.store(f.name, factory[f.name])
        self.velocity = 0.0
        self.position = float(round(self.position))
        self.store("goal_position", int(self.position) + self.get("homing_offset"))
        self.advance(now)

    # -- motion ----------------------------------------------------------------------------------
    def touch(self, now: float) -> None:
        """The host talked to this servo: restart its bus watchdog."""
        self.advance(now)
        self.last_contact = now

    def advance(self, now: float) -> None:
        wd = self.get("bus_watchdog")
        if self.torque_enabled and 0 < wd <= 127 and now - self.last_contact > wd * WATCHDOG_UNIT_S:
            trip = self.last_contact + wd * WATCHDOG_UNIT_S
            self._move(max(trip, self.t))
            self.store("bus_watchdog", WATCHDOG_TRIPPED)
            self.velocity = 0.0
        self._move(now)
        self._publish(now)

    def _speed_limit(self) -> float:
        """ticks/s toward a position goal."""
        profile = self.get("profile_velocity")
        rpm = profile * ct.VELOCITY_UNIT_RPM if profile > 0 else self.model.no_load_rpm
        return min(rpm, self.model.no_load_rpm) / 60.0 * ct.TICKS_PER_REV

    def _move(self, now: float) -> None:
        dt = now - self.t
        if dt <= 0:
            return
        self.t = now
        mode = self.mode
        stopped = not self.torque_enabled or self.get("bus_watchdog") == WATCHDOG_TRIPPED
        if stopped:
            self.velocity = 0.0
            return
        if mode == ct.VELOCITY:
            self.velocity = self.get("goal_velocity") * ct.VELOCITY_UNIT_RPM / 60.0 * ct.TICKS_PER_REV
            target = self.position + self.velocity * dt
        elif mode in (ct.POSITION, ct.EXTENDED_POSITION, ct.CURRENT_POSITION):
            goal = self.get("goal_position") - self.get("homing_offset")
            step = goal - self.position
            limit = self._speed_limit() * dt
            target = self.position + max(-limit, min(limit, step))
            # Present velocity at ``now``: full speed while still on the way, zero once arrived.
            self.velocity = 0.0 if target == goal else math.copysign(self._speed_limit(), step)
        else:
            self.velocity = 0.0
            return
        if self.obstacle is not None and self._crosses_obstacle(target):
            target = self.obstacle
            self.velocity = 0.0
        self.position = target

    def _crosses_obstacle(self, target: float) -> bool:
        lo, hi = sorted((self.position, target))
        if not lo <= self.obstacle <= hi or target == self.obstacle:
            return False
        side = self.obstacle_side
        return side == 0 or (target - self.obstacle) * side > 0

    def pushing(self) -> bool:
        """At the obstacle with the goal beyond it: the motor pushes against it."""
        if self.obstacle is None or abs(self.position - self.obstacle) >= 0.5:
            return False
        error = self.get("goal_position") - self.get("homing_offset") - self.position
        return abs(error) > 1 and (self.obstacle_side == 0 or error * self.obstacle_side > 0)

    def _publish(self, now: float) -> None:
        present = self.position + self.get("homing_offset")
        self.store("present_position", int(round(present)))
        units = self.velocity * 60.0 / ct.TICKS_PER_REV / ct.VELOCITY_UNIT_RPM
        self.store("present_velocity", int(round(units)))
        self.store("present_current", self._current())
        moving = abs(self.velocity) > 1e-6
        self.store("moving", int(moving))
        self.store("realtime_tick", int(now * 1000) % 32768)
        self.store("present_input_voltage", int(round(self.voltage / ct.VOLTAGE_UNIT)))
        self.store("present_temperature", self.temperature)

    def _current(self) -> int:
        if not self.torque_enabled:
            return 0
        sign = 1.0
        if self.mode in (ct.POSITION, ct.EXTENDED_POSITION, ct.CURRENT_POSITION):
            error = self.get("goal_position") - self.get("homing_offset") - self.position
            sign = math.copysign(1.0, error) if error else 1.0
            if self.pushing():
                limit = self.get("current_limit")
                push = STALL_CURRENT_PER_TICK * abs(error) if self.load is None else abs(self.load)
                return int(sign * min(limit, push))
        elif self.velocity:
            sign = math.copysign(1.0, self.velocity)
        return int(sign * (MOVING_CURRENT if abs(self.velocity) > 1e-6 else HOLDING_CURRENT))
