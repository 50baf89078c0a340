"""``devlearn setup-motors``: new servos (all id 1 at 57600) given the config's ids and bus rate one at
a time, on the emulator; then doctor and check find the bus as a set-up robot's."""

from __future__ import annotations

import io
import json

import pytest

from backends.emulated import DEFAULT_CONFIG
from backends.emulated.dynamixel import DxlBusEmulator, ServoSpec
from backends.serial.dynamixel import setup
from backends.serial.dynamixel.bus import ServoBus
from devlearn.app.cli import main
from robot_hal import ConfigError, HalConnectionError, SafetyCounters, robot_class

WINDOW_S = 0.02  # the emulator answers a broadcast ping at once


def factory_config(tmp_path, extra: str = "") -> tuple:
    """config/emulated.toml without the twin, its servos out of the box, their EEPROM kept in a file."""
    text = DEFAULT_CONFIG.read_text().replace('world = "twin"', 'world = "none"')
    # A shorter wait for late replies: an id write is answered from the new id, which the SDK does not hear.
    text = text.replace("reply_allowance_s = 0.25", "reply_allowance_s = 0.05")
    text = text.replace("[emulator]\n", f'[emulator]\nfactory_fresh = true\neeprom = "eeprom.json"\n{extra}', 1)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path, tmp_path / "eeprom.json"


@pytest.fixture
def bus_on():
    """A ServoBus on an emulator of ``specs``, opened at 57600."""
    opened = []

    def make(specs):
        emu = DxlBusEmulator(specs, sleep=False).start()
        bus = ServoBus(emu.port, setup.FACTORY_RATE, {}, SafetyCounters(), retries=1)
        bus.open()
        opened.append((emu, bus))
        return emu, bus

    yield make
    for emu, bus in opened:
        bus.close()
        emu.stop()


def test_a_servo_at_any_id_and_rate_is_found_and_moved_to_the_configs(bus_on):
    emu, bus = bus_on([ServoSpec(42, 1060, baud_code=4)])  # id 42 at 2 Mbit/s
    found = setup.find_single(bus, "pan", WINDOW_S)
    assert (found.id, found.model, found.baud_rate) == (42, 1060, 2_000_000)
    done = setup.assign(bus, found, 5, 1_000_000)
    assert (done.id, done.baud_rate) == (5, 1_000_000)
    servo = emu.chain[0]
    assert (servo.get("id"), servo.get("baud_rate"), servo.get("torque_enable")) == (5, 3, 0)


def test_torque_is_turned_off_before_the_eeprom_is_written(bus_on):
    emu, bus = bus_on([ServoSpec(1, 1020, baud_code=1)])
    emu.chain[0].store("torque_enable", 1)  # a servo left torqued: its EEPROM is locked
    done = setup.assign(bus, setup.find_single(bus, "shoulder", WINDOW_S), 3, 1_000_000)
    assert done.id == 3 and emu.chain[0].get("torque_enable") == 0


def test_two_new_servos_on_the_line_are_refused(bus_on):
    _, bus = bus_on([ServoSpec(1, 1020, baud_code=1), ServoSpec(1, 1020, baud_code=1)])
    with pytest.raises(HalConnectionError, match="shares an id.*connect only one"):
        setup.find_single(bus, "shoulder", WINDOW_S)


def test_two_servos_with_different_ids_are_refused(bus_on):
    _, bus = bus_on([ServoSpec(1, 1020, baud_code=1), ServoSpec(7, 1060, baud_code=1)])
    with pytest.raises(HalConnectionError, match="2 servos answer .ids 1, 7"):
        setup.find_single(bus, "shoulder", WINDOW_S)


def test_an_empty_line_says_what_to_check(bus_on):
    _, bus = bus_on([])
    with pytest.raises(HalConnectionError, match="no servo answers .* at any baud rate"):
        setup.find_single(bus, "shoulder", WINDOW_S)


def test_a_servo_of_another_model_than_the_config_says_is_refused(tmp_path):
    path, _ = factory_config(tmp_path)
    tool = robot_class("emulated").motor_setup()
    with tool.session(path) as session:
        tool.wiring(session, lambda text: None).connect("pan", "connect only pan")  # pan is an XL430
        with pytest.raises(ConfigError, match="serial.servos.shoulder: the servo connected is a XL430-W250"):
            session.find("shoulder")  # the operator connected the wrong one


def test_setup_motors_brings_factory_fresh_servos_to_a_bus_that_doctor_passes(tmp_path, monkeypatch, capsys):
    path, eeprom = factory_config(tmp_path)
    assert main(["find-port", "--list"]) == 0  # the bring-up's first step (the emulator's pty is its own)
    assert main(["doctor", "--backend", "emulated", "--config", str(path), "--no-baud-scan"]) == 1
    assert main(["check", "--backend", "emulated", "--config", str(path)]) == 1
    assert "no answer from servo 1 (shoulder), 2 (elbow)" in capsys.readouterr().err
    joints = ("shoulder", "elbow", "wrist", "gripper", "pan", "tilt", "m1", "m2")
    monkeypatch.setattr("sys.stdin", io.StringIO("\n" * (len(joints) + 1)))  # Enter at every prompt
    assert main(["setup-motors", "--backend", "emulated", "--config", str(path)]) == 0
    out = capsys.readouterr().out
    for joint in joints:
        assert f"connect only the {joint} servo" in out
    assert out.count("found servo id 1 ") == len(joints) and "at 57600 bit/s" in out
    assert "now servo id 8 (XL430-W250) at 1000000 bit/s (read back)" in out
    assert "chain at 1000000 bit/s: all answer" in out
    kept = json.loads(eeprom.read_text())
    assert {j: (e["id"], e["baud_rate"]) for j, e in kept.items()} == {j: (i, 3) for i, j in enumerate(joints, 1)}
    assert main(["doctor", "--backend", "emulated", "--config", str(path)]) == 0
    assert "8/8 servos answer; bus OK" in capsys.readouterr().out
    assert main(["check", "--backend", "emulated", "--config", str(path)]) == 0


def test_setup_motors_input_ending_early_is_one_line(tmp_path, monkeypatch, capsys):
    path, eeprom = factory_config(tmp_path)
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))  # the shoulder only
    assert main(["setup-motors", "--backend", "emulated", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "input ended at 'connect only the elbow servo" in err and "\n" not in err
    assert json.loads(eeprom.read_text())["shoulder"] == {"id": 1, "baud_rate": 3}  # what was done is kept


@pytest.mark.parametrize("argv, message", [
    (["--backend", "sim"], "invalid choice"),
    (["--backend", "emulated", "--joints", "knee"], "--joints: knee: not a servo of the config"),
    (["--backend", "emulated", "--config", "/nonexistent.toml"], "no such file"),
    (["--backend", "serial"], "--config config/robot.toml"),
])
def test_bad_input_is_one_line_exit_2(argv, message, capsys):
    try:
        code = main(["setup-motors", *argv])
    except SystemExit as e:  # argparse's own refusals
        code = e.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_sim_has_no_motors_to_set_up():
    with pytest.raises(ConfigError, match="setup-motors: --backend sim has no servos"):
        robot_class("sim").motor_setup()


def odrive_factory_config(tmp_path, channel: str):
    """The factory-fresh config with the wheels on two new ODrives (unaddressed: node 63) on virtual CAN."""
    path, eeprom = factory_config(tmp_path)
    text = path.read_text().replace('wheels = "dynamixel"', 'wheels = "odrive"')
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("m1 = {", "m2 = {")))
    text += (f'\n[can]\ninterface = "virtual"\nchannel = "{channel}"\nbitrate = 250000\n'
             "[can.motors.m1]\nnode_id = 0\ndirection = 1\n[can.motors.m2]\nnode_id = 1\ndirection = -1\n")
    path.write_text(text)
    return path, eeprom


def test_setup_motors_gives_new_odrives_their_node_ids(tmp_path, monkeypatch, capsys):
    path, eeprom = odrive_factory_config(tmp_path, f"setup-motors-{tmp_path.name}")
    assert main(["doctor", "--backend", "emulated", "--config", str(path), "--no-baud-scan"]) == 1
    monkeypatch.setattr("sys.stdin", io.StringIO("\n" * 9))  # six servos, two ODrives, the whole chain
    assert main(["setup-motors", "--backend", "emulated", "--config", str(path)]) == 0
    out = capsys.readouterr().out
    assert "connect only the m1 ODrive to the CAN bus (power on; it becomes node 0)" in out
    assert out.count("found ODrive node 63") == 2 and "m2: now ODrive node 1 (saved, heard after a reboot)" in out
    assert json.loads(eeprom.read_text())["can.motors"] == {"m1": 0, "m2": 1}
    assert main(["doctor", "--backend", "emulated", "--config", str(path)]) == 0
    assert "6/6 servos answer; bus OK" in capsys.readouterr().out


def test_two_odrives_on_the_bus_are_refused(tmp_path):
    path, _ = odrive_factory_config(tmp_path, f"setup-motors-{tmp_path.name}")
    tool = robot_class("emulated").motor_setup()
    with tool.session(path) as session:
        wiring = tool.wiring(session, lambda text: None)
        wiring.connect("m1", "connect only m1")
        session.assign_node("m1", session.find_node("m1"))
        wiring.connect(None, "connect both")  # m1 now node 0, m2 still new (63)
        with pytest.raises(HalConnectionError, match=r"m2: 2 ODrive nodes heard \(ids 0, 63\); connect only one"):
            session.find_node("m2")


def test_new_servos_under_the_twin_are_one_line_not_a_traceback(tmp_path, capsys):
    path, _ = factory_config(tmp_path)
    path.write_text(path.read_text().replace('world = "none"', 'world = "twin"'))
    assert main(["check", "--backend", "emulated", "--config", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert "HalConnectionError: servo bus" in err and "no answer from servo 1 (shoulder)" in err and "\n" not in err
