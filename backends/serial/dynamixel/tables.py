"""The Dynamixel facts the driver is built on: Protocol 2.0 instruction and error codes, and the
X-series control table (XL430-W250, XM430-W350, XM430-W210): addresses, sizes, access, units, models.

The driver owns them (LeRobot keeps ``motors/dynamixel/tables.py`` beside its bus the same way); the
emulator (backends/emulated/dynamixel) imports them from here, never the other way round. Addresses and
units from the ROBOTIS e-Manual. EEPROM is everything below address 64 and is writable only with
torque off.
"""

from __future__ import annotations

from dataclasses import dataclass

BROADCAST_ID = 0xFE
MAX_ID = 0xFC

# Instructions.
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
REBOOT, CLEAR = 0x08, 0x10
STATUS, SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x55, 0x82, 0x83, 0x92, 0x93

# Error byte of a status packet: bit 7 flags a hardware fault, the low bits a processing error number.
ERR_ALERT = 0x80
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE = 1, 2, 3, 4
ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 5, 6, 7
ERROR_NAMES = {
    ERR_RESULT_FAIL: "result fail",
    ERR_INSTRUCTION: "instruction error",
    ERR_CRC: "CRC error",
    ERR_DATA_RANGE: "data range error",
    ERR_DATA_LENGTH: "data length error",
    ERR_DATA_LIMIT: "data limit error",
    ERR_ACCESS: "access error",
}


@dataclass(frozen=True)
class Field:
    name: str
    address: int
    size: int
    writable: bool = True
    signed: bool = False


FIELDS = (
    Field("model_number", 0, 2, writable=False),
    Field("model_information", 2, 4, writable=False),
    Field("firmware_version", 6, 1, writable=False),
    Field("id", 7, 1),
    Field("baud_rate", 8, 1),
    Field("return_delay_time", 9, 1),
    Field("drive_mode", 10, 1),
    Field("operating_mode", 11, 1),
    Field("secondary_id", 12, 1),
    Field("protocol_type", 13, 1),
    Field("homing_offset", 20, 4, signed=True),
    Field("moving_threshold", 24, 4),
    Field("temperature_limit", 31, 1),
    Field("max_voltage_limit", 32, 2),
    Field("min_voltage_limit", 34, 2),
    Field("pwm_limit", 36, 2),
    Field("current_limit", 38, 2),
    Field("velocity_limit", 44, 4),
    Field("max_position_limit", 48, 4),
    Field("min_position_limit", 52, 4),
    Field("shutdown", 63, 1),
    Field("torque_enable", 64, 1),
    Field("led", 65, 1),
    Field("status_return_level", 68, 1),
    Field("registered_instruction", 69, 1, writable=False),
    Field("hardware_error_status", 70, 1, writable=False),
    Field("velocity_i_gain", 76, 2),
    Field("velocity_p_gain", 78, 2),
    Field("position_d_gain", 80, 2),
    Field("position_i_gain", 82, 2),
    Field("position_p_gain", 84, 2),
    Field("bus_watchdog", 98, 1),
    Field("goal_pwm", 100, 2, signed=True),
    Field("goal_current", 102, 2, signed=True),
    Field("goal_velocity", 104, 4, signed=True),
    Field("profile_acceleration", 108, 4),
    Field("profile_velocity", 112, 4),
    Field("goal_position", 116, 4, signed=True),
    Field("realtime_tick", 120, 2, writable=False),
    Field("moving", 122, 1, writable=False),
    Field("moving_status", 123, 1, writable=False),
    Field("present_pwm", 124, 2, writable=False, signed=True),
    Field("present_current", 126, 2, writable=False, signed=True),
    Field("present_velocity", 128, 4, writable=False, signed=True),
    Field("present_position", 132, 4, writable=False, signed=True),
    Field("velocity_trajectory", 136, 4, writable=False, signed=True),
    Field("position_trajectory", 140, 4, writable=False, signed=True),
    Field("present_input_voltage", 144, 2, writable=False),
    Field("present_temperature", 146, 1, writable=False),
)
BY_NAME = {f.name: f for f in FIELDS}
BY_ADDRESS = {f.address: f for f in FIELDS}
TABLE_SIZE = 147
EEPROM_END = 64  # addresses below are EEPROM

# Operating modes.
CURRENT, VELOCITY, POSITION, EXTENDED_POSITION, CURRENT_POSITION, PWM = 0, 1, 3, 4, 5, 16

# Hardware error status bits (address 70).
HW_INPUT_VOLTAGE, HW_OVERHEATING, HW_ENCODER, HW_ELECTRICAL_SHOCK, HW_OVERLOAD = 0x01, 0x04, 0x08, 0x10, 0x20
HARDWARE_ERROR_MEANINGS = {
    HW_INPUT_VOLTAGE: "input voltage error",
    HW_OVERHEATING: "overheating",
    HW_ENCODER: "motor encoder error",
    HW_ELECTRICAL_SHOCK: "electrical shock",
    HW_OVERLOAD: "overload",
}
# What to check for each bit. A set bit stays set (and, for the bits of the servo's Shutdown setting,
# torque stays off) until the servo is rebooted.
HARDWARE_ERROR_ADVICE = {
    HW_INPUT_VOLTAGE: "check the supply and its cable",
    HW_OVERHEATING: "let it cool down and check what loads it",
    HW_ENCODER: "check the motor",
    HW_ELECTRICAL_SHOCK: "check the wiring for a short",
    HW_OVERLOAD: "free the joint (blocked, or carrying too much)",
}

BAUD_RATES = {
    0: 9_600,
    1: 57_600,
    2: 115_200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}

# Units.
TICKS_PER_REV = 4096
VELOCITY_UNIT_RPM = 0.229  # goal / present / profile velocity
VOLTAGE_UNIT = 0.1  # present input voltage, volts per unit
RETURN_DELAY_UNIT_S = 2e-6


@dataclass(frozen=True)
class Model:
    number: int
    name: str
    # No-load speed at 12 V (11.1 V for the XL430), rpm: the fastest a servo moves with profile velocity 0.
    no_load_rpm: float
    # Unit of present current (A per unit); the XL430 reports load in 0.1 % instead (None).
    current_unit_a: float | None
    current_limit: int
    operating_modes: frozenset[int]
    max_voltage: int  # 0.1 V
    min_voltage: int


MODELS = {
    1060: Model(
        1060, "XL430-W250", 57.0, None, 1000, frozenset({VELOCITY, POSITION, EXTENDED_POSITION, PWM}), 140, 60
    ),
    1020: Model(
        1020,
        "XM430-W350",
        46.0,
        2.69e-3,
        1193,
        frozenset({CURRENT, VELOCITY, POSITION, EXTENDED_POSITION, CURRENT_POSITION, PWM}),
        160,
        95,
    ),
    1030: Model(
        1030,
        "XM430-W210",
        77.0,
        2.69e-3,
        1193,
        frozenset({CURRENT, VELOCITY, POSITION, EXTENDED_POSITION, CURRENT_POSITION, PWM}),
        160,
        95,
    ),
}


def model_name(number: int) -> str:
    model = MODELS.get(number)
    return model.name if model else f"model {number}"


def hardware_error_meaning(bits: int) -> str:
    """The set bits of Hardware Error Status, in words."""
    names = [text for bit, text in HARDWARE_ERROR_MEANINGS.items() if bits & bit]
    unknown = bits & ~sum(HARDWARE_ERROR_MEANINGS)
    if unknown:
        names.append(f"unknown bits 0x{unknown:02x}")
    return ", ".join(names) or "no error"


def hardware_error_advice(bits: int) -> str:
    """What to check for the set bits of Hardware Error Status, and how to clear a shutdown."""
    checks = [text for bit, text in HARDWARE_ERROR_ADVICE.items() if bits & bit]
    return "; ".join(checks + ["then reboot the servo (power cycle, or the reboot instruction) to clear it"])
