"""CAN Simple frames byte for byte, and the [can] config table."""

from __future__ import annotations

import math
import struct

import pytest

from backends.serial.odrive import CanConfig, open_bus
from backends.serial.odrive import protocol as odrive
from robot_hal import ConfigError
from robot_hal.configfile import build


def test_documented_vector_set_input_vel():
    msg = odrive.set_input_vel(1, -2.5, 0.25)
    assert msg.arbitration_id == 0x02D
    assert not msg.is_extended_id
    assert bytes(msg.data) == bytes.fromhex("00 00 20 c0 00 00 80 3e")
    assert odrive.decode_input_vel(msg.data) == (-2.5, 0.25)


def test_ids_pack_node_and_command():
    assert odrive.arbitration_id(0, odrive.Cmd.HEARTBEAT) == 0x001
    assert odrive.arbitration_id(0x3F, odrive.Cmd.CLEAR_ERRORS) == 0x7F8
    assert odrive.split_id(0x7F8) == (0x3F, 0x18)
    for node in (0, 1, 17, 63):
        for cmd in odrive.Cmd:
            assert odrive.split_id(odrive.arbitration_id(node, cmd)) == (node, cmd)
    with pytest.raises(ValueError, match="node id 64"):
        odrive.set_input_vel(64, 0.0)


@pytest.mark.parametrize("msg, arb_id, data", [
    (odrive.set_axis_state(2, odrive.AxisState.CLOSED_LOOP_CONTROL), 0x047, "08 00 00 00"),
    (odrive.set_axis_state(2, odrive.AxisState.IDLE), 0x047, "01 00 00 00"),
    (odrive.set_controller_mode(1, odrive.ControlMode.VELOCITY, odrive.InputMode.VEL_RAMP), 0x02B,
     "02 00 00 00 02 00 00 00"),
    (odrive.clear_errors(3), 0x078, ""),
    (odrive.reboot(3), 0x076, ""),
    (odrive.estop(3), 0x062, ""),
    (odrive.heartbeat(1, 0x800, 8), 0x021, "00 08 00 00 08 00 00 00"),
    (odrive.encoder_estimates(1, 1.0, -0.5), 0x029, "00 00 80 3f 00 00 00 bf"),
])
def test_frames(msg, arb_id, data):
    assert msg.arbitration_id == arb_id
    assert bytes(msg.data) == bytes.fromhex(data)


def test_decoders_round_trip_and_reject_short_frames():
    hb = odrive.decode_heartbeat(odrive.heartbeat(5, 0x00040200, 1).data)
    assert hb == odrive.Heartbeat(0x00040200, 1)
    enc = odrive.decode_encoder_estimates(odrive.encoder_estimates(5, 12.25, -3.5).data)
    assert (enc.pos, enc.vel) == (12.25, -3.5)
    assert odrive.decode_axis_state(odrive.set_axis_state(0, 8).data) == 8
    assert odrive.decode_controller_mode(odrive.set_controller_mode(0, 2, 1).data) == (2, 1)
    # A 5-byte heartbeat (older firmware) is enough; 4 bytes is not.
    assert odrive.decode_heartbeat(struct.pack("<IB", 1, 8)).axis_state == 8
    with pytest.raises(ValueError, match="Heartbeat"):
        odrive.decode_heartbeat(b"\x00\x00\x00\x00")
    with pytest.raises(ValueError, match="Get_Encoder_Estimates"):
        odrive.decode_encoder_estimates(b"\x00" * 7)


def test_error_and_state_names():
    assert odrive.describe_axis_error(0) == "0x00000000 (none)"
    assert odrive.describe_axis_error(0xA00) == "0x00000a00 (CONTROLLER_FAILED|WATCHDOG_TIMER_EXPIRED)"
    assert odrive.describe_axis_error(0x80000000) == "0x80000000 (0x80000000)"
    assert odrive.describe_axis_state(8) == "closed_loop_control"
    assert odrive.describe_axis_state(42) == "state 42"


def test_node_filter_passes_only_its_node():
    f = odrive.node_filter(7)
    for node in range(64):
        for cmd in (0x01, 0x09, 0x1F):
            passes = (odrive.arbitration_id(node, cmd) & f["can_mask"]) == (f["can_id"] & f["can_mask"])
            assert passes == (node == 7)


def test_config_from_table():
    cfg = build(CanConfig, {"interface": "slcan", "channel": "/dev/ttyACM0", "gear_ratio": 9.0,
                            "options": {"tty_baudrate": 115200},
                            "motors": {"m1": {"node_id": 4}, "m2": {"node_id": 5, "direction": -1}}},
                source="robot.toml", key="can")
    assert cfg.node_ids == (4, 5)
    assert cfg.motors["m1"].direction == 1 and cfg.motors["m2"].direction == -1
    assert cfg.options["tty_baudrate"] == 115200
    assert cfg.node_name(5) == "ODrive node 5 (m2)"
    assert math.isclose(cfg.gear_ratio, 9.0)
    assert CanConfig().motors["m2"].direction == -1  # default: mirrored right wheel


@pytest.mark.parametrize("table, fragment", [
    ({"motors": {"m1": {"node_id": 1}, "m2": {"node_id": 1}}}, "can: motors: node ids must differ"),
    ({"motors": {"m1": {"node_id": 1, "direction": 2}, "m2": {"node_id": 2}}}, "direction must be 1 or -1"),
    ({"motors": {"m1": {"node_id": 64}, "m2": {"node_id": 2}}},
     "can.motors.m1.node_id: expected a value <= 63"),
    ({"motors": {"m2": {"node_id": 1}, "m1": {"node_id": 2}}}, "expected m1, m2 in that order"),
    ({"gear_ratio": 0}, "can.gear_ratio: expected a value > 0.0"),
    ({"input_mode": "torque"}, "can.input_mode: expected one of"),
    ({"bitrat": 500000}, "can.bitrat: unknown key"),
])
def test_config_errors_name_file_and_key(table, fragment):
    with pytest.raises(ConfigError) as info:
        build(CanConfig, table, source="robot.toml", key="can")
    assert str(info.value).startswith("robot.toml: can")
    assert fragment in str(info.value)


def test_unset_interface_and_channel_come_from_python_can_config(monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "devlearn-env-channel")
    config = CanConfig(interface=None, channel=None, bitrate=None)
    bus = open_bus(config)
    try:
        assert type(bus).__name__ == "VirtualBus" and "devlearn-env-channel" in bus.channel_info
    finally:
        bus.shutdown()
    assert config.where == "CAN default channel (from python-can config)"
