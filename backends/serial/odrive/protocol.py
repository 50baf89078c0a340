"""ODrive "CAN Simple" protocol: frame ids, payload layouts and the codes the wheel driver needs.

An 11-bit id is ``node_id << 5 | cmd_id``; payloads are little-endian with f32 floats (ODrive docs,
can-protocol; see /work/shared/reference/protocols.md). Positions are motor turns, velocities
turns/s: these units never leave this package.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

import can

MAX_NODE_ID = 0x3F
CMD_BITS = 5
CMD_MASK = (1 << CMD_BITS) - 1


class Cmd(IntEnum):
    HEARTBEAT = 0x001
    ESTOP = 0x002
    SET_AXIS_NODE_ID = 0x006
    SET_AXIS_STATE = 0x007
    GET_ENCODER_ESTIMATES = 0x009
    SET_CONTROLLER_MODE = 0x00B
    SET_INPUT_VEL = 0x00D
    REBOOT = 0x016
    CLEAR_ERRORS = 0x018


class RebootAction(IntEnum):
    """Reboot's optional payload byte (firmware 0.6): what the node does before it restarts. Firmware
    0.5 takes no payload and only reboots: a node id set there must be saved over USB (odrivetool,
    ``save_configuration()``)."""

    REBOOT = 0
    SAVE_CONFIGURATION = 1
    ERASE_CONFIGURATION = 2


class AxisState(IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8


class ControlMode(IntEnum):
    VOLTAGE = 0
    TORQUE = 1
    VELOCITY = 2
    POSITION = 3


class InputMode(IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2


# Axis error bits (ODrive firmware 0.5.x), for one-line fault messages.
AXIS_ERRORS = {
    0x00000001: "INVALID_STATE",
    0x00000040: "MOTOR_FAILED",
    0x00000080: "SENSORLESS_ESTIMATOR_FAILED",
    0x00000100: "ENCODER_FAILED",
    0x00000200: "CONTROLLER_FAILED",
    0x00000800: "WATCHDOG_TIMER_EXPIRED",
    0x00001000: "MIN_ENDSTOP_PRESSED",
    0x00002000: "MAX_ENDSTOP_PRESSED",
    0x00004000: "ESTOP_REQUESTED",
    0x00020000: "HOMING_WITHOUT_ENDSTOP",
    0x00040000: "OVER_TEMP",
    0x00080000: "UNKNOWN_POSITION",
}
ESTOP_REQUESTED = 0x00004000


def describe_axis_error(code: int) -> str:
    """``0x00000840 (CONTROLLER_FAILED|WATCHDOG_TIMER_EXPIRED)``; unknown bits shown as hex."""
    if code == 0:
        return "0x00000000 (none)"
    names = [name for bit, name in AXIS_ERRORS.items() if code & bit]
    rest = code & ~sum(bit for bit in AXIS_ERRORS if code & bit)
    if rest:
        names.append(f"0x{rest:x}")
    return f"0x{code:08x} ({'|'.join(names)})"


def describe_axis_state(state: int) -> str:
    try:
        return AxisState(state).name.lower()
    except ValueError:
        return f"state {state}"


# -- ids ------------------------------------------------------------------------------------------
def arbitration_id(node_id: int, cmd: int) -> int:
    if not 0 <= node_id <= MAX_NODE_ID:
        raise ValueError(f"ODrive node id {node_id} outside 0..{MAX_NODE_ID}")
    if not 0 <= cmd <= CMD_MASK:
        raise ValueError(f"ODrive command id {cmd} outside 0..{CMD_MASK}")
    return node_id << CMD_BITS | cmd


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an 11-bit frame id."""
    return arbitration_id >> CMD_BITS, arbitration_id & CMD_MASK


def node_filter(node_id: int) -> dict:
    """A python-can filter passing every frame of one node (all 32 commands)."""
    return {"can_id": node_id << CMD_BITS, "can_mask": 0x7FF & ~CMD_MASK, "extended": False}


def _frame(node_id: int, cmd: int, data: bytes = b"") -> can.Message:
    return can.Message(arbitration_id=arbitration_id(node_id, cmd), data=data, is_extended_id=False)


# -- host -> node ---------------------------------------------------------------------------------
def set_axis_state(node_id: int, state: int) -> can.Message:
    return _frame(node_id, Cmd.SET_AXIS_STATE, struct.pack("<I", int(state)))


def set_controller_mode(node_id: int, control_mode: int, input_mode: int) -> can.Message:
    return _frame(node_id, Cmd.SET_CONTROLLER_MODE, struct.pack("<ii", int(control_mode), int(input_mode)))


def set_input_vel(node_id: int, vel: float, torque_ff: float = 0.0) -> can.Message:
    """Velocity setpoint (motor turns/s) and torque feed-forward (Nm)."""
    return _frame(node_id, Cmd.SET_INPUT_VEL, struct.pack("<ff", vel, torque_ff))


def clear_errors(node_id: int) -> can.Message:
    return _frame(node_id, Cmd.CLEAR_ERRORS)


def reboot(node_id: int, action: RebootAction | None = None) -> can.Message:
    return _frame(node_id, Cmd.REBOOT, b"" if action is None else bytes([int(action)]))


def set_axis_node_id(node_id: int, new_node_id: int) -> can.Message:
    """The axis answers as ``new_node_id`` from now on (until a reboot, unless the configuration is saved)."""
    if not 0 <= new_node_id <= MAX_NODE_ID:
        raise ValueError(f"ODrive node id {new_node_id} outside 0..{MAX_NODE_ID}")
    return _frame(node_id, Cmd.SET_AXIS_NODE_ID, struct.pack("<I", new_node_id))


def save_configuration(node_id: int) -> can.Message:
    """Save the configuration (the node id among it) and reboot: Reboot with its save action."""
    return reboot(node_id, RebootAction.SAVE_CONFIGURATION)


def estop(node_id: int) -> can.Message:
    return _frame(node_id, Cmd.ESTOP)


# -- node -> host ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Heartbeat:
    axis_error: int
    axis_state: int


@dataclass(frozen=True)
class EncoderEstimates:
    pos: float  # turns
    vel: float  # turns/s


def heartbeat(node_id: int, axis_error: int, axis_state: int) -> can.Message:
    return _frame(node_id, Cmd.HEARTBEAT, struct.pack("<IB3x", axis_error, axis_state))


def encoder_estimates(node_id: int, pos: float, vel: float) -> can.Message:
    return _frame(node_id, Cmd.GET_ENCODER_ESTIMATES, struct.pack("<ff", pos, vel))


def _need(data: bytes | bytearray, size: int, what: str) -> bytes:
    if len(data) < size:
        raise ValueError(f"{what}: payload of {len(data)} bytes, expected at least {size}")
    return bytes(data[:size])


def decode_heartbeat(data: bytes | bytearray) -> Heartbeat:
    error, state = struct.unpack("<IB", _need(data, 5, "Heartbeat"))
    return Heartbeat(error, state)


def decode_encoder_estimates(data: bytes | bytearray) -> EncoderEstimates:
    return EncoderEstimates(*struct.unpack("<ff", _need(data, 8, "Get_Encoder_Estimates")))


def decode_node_id(data: bytes | bytearray) -> int:
    return struct.unpack("<I", _need(data, 4, "Set_Axis_Node_ID"))[0]


def decode_reboot_action(data: bytes | bytearray) -> RebootAction:
    """A Reboot without payload (firmware 0.5) is a plain reboot."""
    return RebootAction(data[0]) if len(data) else RebootAction.REBOOT


def decode_axis_state(data: bytes | bytearray) -> int:
    return struct.unpack("<I", _need(data, 4, "Set_Axis_State"))[0]


def decode_controller_mode(data: bytes | bytearray) -> tuple[int, int]:
    return struct.unpack("<ii", _need(data, 8, "Set_Controller_Mode"))


def decode_input_vel(data: bytes | bytearray) -> tuple[float, float]:
    return struct.unpack("<ff", _need(data, 8, "Set_Input_Vel"))
