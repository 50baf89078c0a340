"""``devlearn calibrate servos`` against the servo emulator: scripted answers with a known, non-default
mounting (offsets, reversed joints) are recovered, the serial backend then reads the truth within one
tick, torque is off on every exit, and mistakes are one-line errors."""

from __future__ import annotations

import argparse
import json
import math

import pytest

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot, load_config
from backends.serial.dynamixel.calibration import RAD_PER_TICK, ServoCalibration
from backends.serial.servo_calibrator import JointRecord, SerialTickReader, calibrate_servos, fit_joint
from calibration import cli
from calibration.servo_cli import HINTS, TerminalOperator
from devlearn.app.cli import main
from robot_hal import ConfigError, JointSpec

# How the emulated joints are "really" mounted: none at the default 2048, three reversed.
TRUTH = {
    "pan": (1900, -1), "tilt": (2300, 1), "shoulder": (1500, -1),
    "elbow": (2600, 1), "wrist": (1800, -1), "gripper": (1000, 1),
}


def answers(tmp_path, truth=TRUTH, margin=0.1) -> tuple:
    """An answers file: each joint can physically move a little beyond its [robot] limits."""
    loaded = load_config(DEFAULT_CONFIG)
    description, config = loaded.description, loaded.serial
    specs = {**description.head, **description.arm}
    data = {n: {"zero_ticks": z, "sign": s, "lower": specs[n].lower - margin, "upper": specs[n].upper + margin}
            for n, (z, s) in truth.items()}
    path = tmp_path / "answers.json"
    path.write_text(json.dumps(data))
    return path, config


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="devlearn calibrate")
    cli.add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


def emulated_config(tmp_path, calibration: str | None) -> object:
    text = DEFAULT_CONFIG.read_text()
    if calibration is not None:
        text = text.replace('[serial]\n', f'[serial]\ncalibration = "{calibration}"\n', 1)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_recovers_offsets_and_directions_and_backend_reads_truth_within_one_tick(tmp_path, capsys):
    path, config = answers(tmp_path)
    out = tmp_path / "servos.json"
    assert run(["servos", "--backend", "emulated", "--answers", str(path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    written = json.loads(out.read_text())
    for name, (zero, sign) in TRUTH.items():
        assert (written[name]["zero_ticks"], written[name]["sign"]) == (zero, sign), name
        assert written[name]["id"] == config.servos[name].id
    assert printed.count("mounted reversed") == 3

    # The serial backend with the written file: emulated servos at known true angles read back right.
    robot = EmulatedRobot.from_config(emulated_config(tmp_path, "servos.json"))
    robot.connect()
    try:
        for fraction in (0.1, 0.5, 0.93):
            truth_rad = {}
            for name, (zero, sign) in TRUTH.items():
                spec = robot.limits[name]
                rad = spec.denormalise(fraction)
                truth_rad[name] = rad
                with robot.emulator.lock:
                    servo = robot.emulator.servo(config.servos[name].id)
                    servo.position = zero + sign * rad / RAD_PER_TICK  # the true physical angle
                    servo.advance(robot.emulator.clock())
            robot.clock.sleep(0.01)  # past the read cache
            read = {**robot.head.read(), **robot.arm.read()}
            for name, rad in truth_rad.items():
                assert abs(read[name] - rad) <= RAD_PER_TICK, (name, fraction, read[name], rad)
        # Enabling with it works (limits inside the servo's range) and commands land where meant.
        robot.enable()
        robot.arm.move({"shoulder": 0.5}, timeout=3.0)
        ticks = robot.emulator.snapshot()[config.servos["shoulder"].id]["present_position"]
        assert abs((ticks - 1500) * -1 * RAD_PER_TICK - 0.5) < 0.02
    finally:
        robot.close()
    assert {s["torque_enable"] for s in robot.emulator.snapshot().values()} == {0}


def test_toml_output_reads_back_and_wheels_are_kept(tmp_path):
    path, _ = answers(tmp_path)
    wheels = {"m1": {"id": 7, "sign": -1}, "m2": {"id": 8, "sign": 1}}
    (tmp_path / "old.json").write_text(json.dumps(wheels))
    config = emulated_config(tmp_path, "old.json")
    out = tmp_path / "servos.toml"
    assert run(["servos", "--backend", "emulated", "--config", str(config), "--answers", str(path),
                "--out", str(out), "--joints", "pan,elbow"]) == 0
    loaded = load_config(emulated_config(tmp_path, "servos.toml"))
    description, serial = loaded.description, loaded.serial
    from backends.serial.robot import servo_calibration

    cal = servo_calibration(description, serial)
    assert (cal["pan"].zero_ticks, cal["pan"].sign) == (1900, -1)
    assert (cal["elbow"].zero_ticks, cal["elbow"].sign) == (2600, 1)
    assert cal["m1"].sign == -1  # kept from the previous file
    assert cal["shoulder"].zero_ticks == 2048  # not calibrated this time: default


def test_torque_stays_off_and_goes_off_on_an_interrupt(tmp_path):
    """An operator who presses Ctrl-C in the middle: the tool exits with every servo limp."""
    robot = EmulatedRobot.from_config()

    class Interrupting:
        def __init__(self):
            self.calls = 0

        def hold(self, joint, instruction):
            torque = {s["torque_enable"] for s in robot.emulator.snapshot().values()}
            assert torque == {0}
            self.calls += 1

        def move(self, joint, instruction, sample):
            sample()
            raise KeyboardInterrupt

    description = load_config(DEFAULT_CONFIG).description
    specs = {**description.head, **description.arm}
    operator = Interrupting()
    with pytest.raises(KeyboardInterrupt):
        try:
            robot.connect()
            calibrate_servos(SerialTickReader(robot), operator, {n: c.id for n, c in robot.calibration.items()},
                             specs, HINTS)
        finally:
            robot.close()
    assert operator.calls == 1
    assert {s["torque_enable"] for s in robot.emulator.snapshot().values()} == {0}


def test_terminal_operator_samples_until_enter():
    lines = iter(["", ""])
    samples = []

    def slow_enter(prompt):
        import time

        time.sleep(0.12)
        return next(lines)

    op = TerminalOperator(read_line=slow_enter, period_s=0.01)
    op.move("pan", "move it", lambda: samples.append(1))
    assert len(samples) >= 5

    def eof(prompt):
        raise EOFError

    with pytest.raises(ConfigError, match="no answer on stdin"):
        TerminalOperator(read_line=eof).hold("pan", "zero")


SPEC = JointSpec("shoulder", -1.2, 1.2, 1.0, 2.0)


def test_a_range_across_the_seam_is_warned_and_cut():
    # Zero at 100 ticks: the negative half of the range lies beyond 0, across the seam (unwrapped < 0).
    low = 100 - 1.3 / RAD_PER_TICK
    record = JointRecord("shoulder", 100, 100 + 300, low, 100 + 1.3 / RAD_PER_TICK, 50)
    cal, warnings = fit_joint(record, 1, SPEC, None)
    assert cal.min_ticks == 0 and cal.sign == 1
    assert any("crosses the servo's 0/4095 seam" in w and "reads 100" in w for w in warnings)
    assert any("less than its limits" in w for w in warnings)


def test_a_zero_pose_beyond_one_turn_is_refused_not_written():
    """The reader refuses such a zero_ticks (position mode cannot reach it): the writer never makes one."""
    record = JointRecord("shoulder", 4100, 4100 + 300, 4100 - 900, 4100 + 900, 50)
    with pytest.raises(ConfigError, match=r"shoulder: the zero pose reads 4100 ticks, beyond one turn"):
        fit_joint(record, 1, SPEC, None)


def test_direction_opposite_to_previous_calibration_is_warned():
    record = JointRecord("shoulder", 2048, 2048 - 400, 2048 - 900, 2048 + 900, 50)
    previous = ServoCalibration("shoulder", 1, 1, 2048)
    cal, warnings = fit_joint(record, 1, SPEC, previous)
    assert cal.sign == -1
    assert any("opposite of the previous calibration" in w for w in warnings)
    assert cal.min_ticks == 2048 - 900 + 12 and cal.max_ticks == 2048 + 900 - 12
    assert math.isclose(cal.to_radians(2048 - 400), 400 * RAD_PER_TICK)


def test_unwrapping_follows_a_sweep_through_the_seam(tmp_path):
    """A joint whose zero reads 4000: its sweep passes 4095 -> 0; the tool sees one continuous range."""
    path, _ = answers(tmp_path, truth={"pan": (4000, 1)})
    out = tmp_path / "seam.json"
    assert run(["servos", "--backend", "emulated", "--answers", str(path), "--out", str(out), "--joints", "pan"]) == 0
    pan = json.loads(out.read_text())["pan"]
    assert (pan["zero_ticks"], pan["sign"], pan["max_ticks"]) == (4000, 1, 4095)


@pytest.mark.parametrize(("argv", "message"), [
    (["servos", "--backend", "sim"], "calibrate servos: --backend sim has no servos to calibrate"),
    (["servos", "--joints", "knee"], "--joints 'knee': expected some of"),
    (["servos", "--backend", "emulated", "--answers", "/nonexistent/answers.json"],
     "/nonexistent/answers.json: no such answers file"),
    (["servos"], "pass --config config/robot.toml"),
])
def test_mistakes_are_one_line_exit_2(argv, message, capsys):
    assert main(["calibrate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


@pytest.mark.parametrize(("change", "message"), [
    ({"sign": 0}, "pan.sign: expected +1 or -1, got 0"),
    ({"sign": True}, "pan.sign: expected +1 or -1, got True"),
    ({"zero_ticks": 2047.5}, "pan.zero_ticks: expected a whole number of ticks, got 2047.5"),
    ({"zero_ticks": "abc"}, "pan.zero_ticks: expected a whole number of ticks, got 'abc'"),
    ({"zero_ticks": math.nan}, "pan.zero_ticks: expected a whole number of ticks, got nan"),
    ({"upper": "abc"}, "pan.upper: expected a finite number of radians, got 'abc'"),
    (5, "pan: expected an object of zero_ticks, sign, lower, upper, got 5"),
])
def test_a_bad_answer_is_one_line_naming_joint_and_value(tmp_path, capsys, change, message):
    path, _ = answers(tmp_path)
    data = json.loads(path.read_text())
    data["pan"] = {**data["pan"], **change} if isinstance(change, dict) else change
    path.write_text(json.dumps(data))  # NaN as JSON's NaN, which json reads back
    out = tmp_path / "servos.json"
    assert main(["calibrate", "servos", "--backend", "emulated", "--answers", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"devlearn: error: {path}: {message}"]
    assert not out.exists()


def test_whole_ticks_written_as_floats_are_accepted(tmp_path):
    from backends.emulated.servo_calibrator import read_answers

    path, _ = answers(tmp_path)
    data = json.loads(path.read_text())
    data["pan"].update(zero_ticks=1900.0, sign=-1.0)
    path.write_text(json.dumps(data))
    pan = read_answers(path)[0]["pan"]
    assert (pan["zero_ticks"], pan["sign"]) == (1900, -1) and isinstance(pan["zero_ticks"], int)


@pytest.mark.parametrize("how", ["same path", "symlink", "dotted"])
def test_out_the_robot_config_is_refused_and_left_alone(tmp_path, capsys, how):
    path, _ = answers(tmp_path)
    config = emulated_config(tmp_path, None)
    before = config.read_text()
    out = {"same path": config, "symlink": tmp_path / "link.toml", "dotted": tmp_path / "." / "robot.toml"}[how]
    if how == "symlink":
        out.symlink_to(config)
    assert main(["calibrate", "servos", "--backend", "emulated", "--config", str(config), "--answers", str(path),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"devlearn: error: {out}: is the robot config {config}; the calibration goes in a file of its "
                   "own (--out FILE)"]
    assert config.read_text() == before


@pytest.mark.parametrize(("name", "text"), [
    ("notes.json", '{"pan": {"id": 5, "comment": "a key no calibration has"}}'),
    ("notes.json", "[1, 2]"),
    ("empty.toml", ""),
    ("other.toml", DEFAULT_CONFIG.read_text()),  # a robot TOML under another name
    ("readme.txt", "not TOML at all ["),
])
def test_an_existing_out_that_is_not_a_servo_calibration_is_not_overwritten(tmp_path, capsys, name, text):
    path, _ = answers(tmp_path)
    out = tmp_path / name
    out.write_text(text)
    assert main(["calibrate", "servos", "--backend", "emulated", "--answers", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"devlearn: error: {out}: exists and is not a servo calibration file; refusing to overwrite it "
                   "(give another --out, or remove it)"]
    assert out.read_text() == text


@pytest.mark.parametrize("name", ["servos.json", "servos.toml"])
def test_a_calibration_the_tool_wrote_is_overwritten(tmp_path, name):
    path, _ = answers(tmp_path)
    out = tmp_path / name
    argv = ["servos", "--backend", "emulated", "--answers", str(path), "--out", str(out), "--joints", "pan"]
    assert run(argv) == 0
    first = out.read_text()
    out.write_text(first.replace("1900", "1901"))
    assert run(argv) == 0
    assert out.read_text() == first


def real_config(tmp_path):
    """config/emulated.toml as a real robot's: the serial backend, a port that does not exist."""
    config = tmp_path / "real.toml"
    config.write_text(DEFAULT_CONFIG.read_text().replace('backend = "emulated"', 'backend = "serial"')
                      .replace("[serial]\n", '[serial]\nport = "/dev/ttyUSB9"\n', 1))
    return config


def test_answers_need_the_emulator(tmp_path, capsys):
    path, _ = answers(tmp_path)
    config = real_config(tmp_path)
    assert main(["calibrate", "servos", "--config", str(config), "--answers", str(path)]) == 2
    assert "use --backend emulated" in capsys.readouterr().err


def test_missing_bus_device_is_one_line(tmp_path, capsys):
    config = real_config(tmp_path)
    assert main(["calibrate", "servos", "--config", str(config), "--out", str(tmp_path / "x.json")]) == 1
    err = capsys.readouterr().err.strip()
    assert "/dev/ttyUSB9" in err and "\n" not in err
    assert not (tmp_path / "x.json").exists()


class FakeJoint:
    """One joint in memory: the reader reads ``ticks``; each move of the operator follows a script."""

    def __init__(self, moves):
        self.ticks = 2048
        self.moves = list(moves)
        self.prompts = []

    def read_ticks(self):
        return {"shoulder": self.ticks}

    def hold(self, joint, instruction):
        self.prompts.append(instruction)
        self.ticks = 2048

    def move(self, joint, instruction, sample):
        self.prompts.append(instruction)
        for t in self.moves.pop(0):
            self.ticks = t
            sample()


def test_a_too_small_positive_move_is_asked_again_then_refused():
    joint = FakeJoint([[2060], [2048 - 200], [2048 - 900, 2048 + 900]])
    result = calibrate_servos(joint, joint, {"shoulder": 1}, {"shoulder": SPEC}, HINTS, joints=("shoulder",))
    assert result.calibrations["shoulder"].sign == -1
    assert "moved only +12 ticks: move it further" in joint.prompts[2]
    stuck = FakeJoint([[2050], [2050], [2050]])
    with pytest.raises(ConfigError, match=r"shoulder: moved only \+2 ticks toward positive"):
        calibrate_servos(stuck, stuck, {"shoulder": 1}, {"shoulder": SPEC}, HINTS, joints=("shoulder",))
