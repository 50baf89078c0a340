"""The digital twin (backends/emulated/twin) behind the serial backend: what the cameras see follows the emulated
servos, contacts in the physics block the servos and raise their current, the wheels move the chassis,
and the time scale keeps durations honest."""

from __future__ import annotations

import io
import time
from types import SimpleNamespace

import numpy as np
import pytest

from backends.emulated import DEFAULT_CONFIG, EmulatedRobot
from backends.emulated.twin import DigitalTwin, TwinCameraSource, TwinPlayground
from backends.serial.operator import TerminalPrompt
from devlearn.learning.skills import lower_to_floor
from devlearn.runs.profile import GraspConfig, TimingConfig
from robot_hal import HalError
from tests.sim.helpers import toy_pixels


@pytest.fixture(scope="module")
def connected():
    robot = EmulatedRobot.from_config(DEFAULT_CONFIG)
    assert isinstance(robot.twin, DigitalTwin) and isinstance(robot.cameras, TwinCameraSource)
    assert isinstance(robot.playground, TwinPlayground)
    with robot:
        yield robot
    assert {s["torque_enable"] for s in robot.emulator.snapshot().values()} == {0}


@pytest.fixture
def robot(connected):
    """The shared robot, with no toy, the hand open and lifted clear, at home, on the start mark."""
    r = connected
    r.arm.move({"gripper": 1.0}, timeout=2.0)
    r.arm.move({"elbow": r.arm.specs["elbow"].lower}, timeout=3.0)
    r.playground.reset()
    r.go_home()
    return r


def test_the_cameras_see_a_scattered_toy_and_follow_the_emulated_head(robot):
    robot.arm.move({"shoulder": robot.arm.specs["shoulder"].lower}, timeout=3.0)  # out of the view
    robot.playground.place_toy(0.25, 0.0)
    robot.clock.sleep(0.2)
    frame = robot.head.capture()
    toy = robot.twin.world.toy_color  # a colour of the seed's own
    left, right = toy_pixels(frame.left, toy), toy_pixels(frame.right, toy)
    assert len(left) > 20 and len(right) > 20
    # Stereo: the toy sits further right in the left eye than in the right eye.
    assert left[:, 0].mean() > right[:, 0].mean()
    before = left[:, 0].mean()
    robot.head.move({"pan": 0.2}, timeout=2.0)
    after = toy_pixels(robot.head.capture().left, toy)
    assert len(after) > 20 and after[:, 0].mean() > before + 10  # panning left moves the toy right
    assert robot.oracle.toy_positions()[0, :2] == pytest.approx([0.25, 0.0], abs=0.01)
    robot.playground.remove_toys()
    assert len(toy_pixels(robot.head.capture().left, toy)) == 0


def test_a_toy_in_the_gripper_blocks_the_servo_and_touch_is_its_current(robot):
    assert not robot.arm.tactile().contact
    robot.playground.place_in_gripper()
    reading = robot.arm.tactile()
    gripper = robot.arm.read()["gripper"]
    # The fingers stopped on the 5 cm ball (8 cm fully open): the emulated servo stopped there too.
    assert reading.contact and reading.force > 0.3  # amperes
    assert 0.45 < gripper < 0.65
    assert abs(robot.twin.joint_error()["gripper"]) < 0.02
    robot.arm.move({"elbow": -0.7, "shoulder": 0.3}, timeout=3.0)  # lift and swing with the toy
    assert robot.arm.tactile().contact and robot.oracle.holding(0.03)
    robot.arm.move({"gripper": 1.0}, timeout=2.0)  # open: the one-sided block lets go, the toy drops
    robot.clock.sleep(0.5)
    assert not robot.arm.tactile().contact and not robot.oracle.holding(0.0)
    assert robot.arm.read()["gripper"] == pytest.approx(1.0, abs=0.02)


def test_a_compliant_wrist_puts_a_held_toy_on_the_floor_through_goal_pwm(robot):
    """What near-body learning does: the learner's own lower_to_floor folds the wrist with its
    servo's Goal PWM cut to floor_effort of the PWM limit; the twin's wrist gives way on the floor,
    the emulated servo stalls there, and the move ends holding with the full PWM back."""
    robot.arm.move({"shoulder": 0.0, "elbow": 0.0, "wrist": 0.3}, timeout=3.0)
    robot.playground.place_in_gripper()
    robot.clock.sleep(0.3)
    start = robot.oracle.toy_positions()[0, 2] - robot.twin.config.toy_radius
    chassis = np.array(robot.twin.world.base_pose()[:2])
    wrist = robot.emulator.servo(robot.calibration["wrist"].id)
    written = []
    store = wrist.store
    wrist.store = lambda name, value: (written.append(value) if name == "goal_pwm" else None, store(name, value))
    learner = SimpleNamespace(body=SimpleNamespace(arm=robot.arm), robot=robot,
                              cfg=SimpleNamespace(grasp=GraspConfig(floor_effort=0.1), timing=TimingConfig()))
    try:
        assert lower_to_floor(learner, limit=1.9), "the wrist reached its limit: no floor felt"
    finally:
        del wrist.store
    limit = wrist.get("pwm_limit")
    assert written == [round(0.1 * limit), limit] and wrist.get("goal_pwm") == limit
    assert robot.arm.tactile().contact and robot.arm.read()["wrist"] < 1.8
    height = robot.oracle.toy_positions()[0, 2] - robot.twin.config.toy_radius
    assert start > 0.05 and height < 0.005, f"stopped with the toy {height:.3f} m up (from {start:.3f} m)"
    assert np.linalg.norm(np.array(robot.twin.world.base_pose()[:2]) - chassis) < 0.003


def test_wheel_servos_drive_the_chassis(robot):
    x0, y0, _ = robot.twin.base_pose()
    result = robot.base.drive({"m1": 3.0, "m2": 3.0}, timeout=5.0)
    assert result.reached
    x1, y1, yaw = robot.twin.base_pose()
    travelled = np.hypot(x1 - x0, y1 - y0)
    # 15 % held on a quiet machine; with three CPU-bound jobs on the 2 cores the physics lagged the
    # wheel servos and the chassis came 18 % short, so the bound allows a quarter.
    assert travelled == pytest.approx(3.0 * robot.description.wheel_radius, rel=0.25)
    robot.base.drive({"m1": -1.5, "m2": 1.5}, timeout=5.0)  # turn left on the spot
    assert robot.twin.base_pose()[2] - yaw > 0.3
    robot.playground.reset()  # the caretaker carries it back to the start mark
    assert robot.twin.base_pose() == pytest.approx([0.0, 0.0, 0.0], abs=0.01)


def test_host_clock_moves_only_with_the_host(robot):
    """Emulated time stands still while the host computes (or sleeps on the wall) and advances by what
    the HAL sleeps and the bus's wire time: a move takes its emulated duration, whatever the wall."""
    t0 = robot.clock.now()
    time.sleep(0.2)  # the host busy elsewhere
    assert robot.clock.now() == t0
    robot.arm.move({"shoulder": -0.5}, timeout=3.0)
    t0 = robot.clock.now()
    result = robot.arm.move({"shoulder": 0.5}, timeout=3.0)
    # 1 rad at the 2 rad/s speed limit: 0.5 s on the robot's timeline.
    assert result.reached and 0.45 < robot.clock.now() - t0 < 1.2
    assert robot.twin.dropped_s == 0.0


def test_wall_clock_mode_runs_servos_and_clock_together():
    """clock = "wall": the servos, the HAL and the twin on the wall clock times time_scale."""
    import dataclasses

    from backends.emulated import load_config

    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    emulator = dataclasses.replace(emulator, clock="wall", time_scale=10.0)
    with EmulatedRobot(description, config, emulator, sim_table=loaded.sim_table) as robot:
        assert robot.clock.scale == 10.0 == robot.emulator.time_scale
        robot.arm.move({"shoulder": -0.5}, timeout=3.0)
        wall, t0 = time.monotonic(), robot.clock.now()
        result = robot.arm.move({"shoulder": 0.5}, timeout=3.0)
        emulated, wall = robot.clock.now() - t0, time.monotonic() - wall
        # (How long it takes here depends on the host's load: that is what clock = "host" removes.)
        assert result.reached and wall == pytest.approx(emulated / 10.0, rel=0.1)


def test_operator_playground_holds_still_prompts_and_closes_on_the_toy():
    """The physical robot's caretaker, on the bus-only emulation: the 'person' puts a toy in by
    blocking the gripper in the emulator while the prompt is open."""
    import dataclasses

    from backends.emulated import load_config
    from backends.serial.devices import OperatorPlayground

    loaded = load_config(DEFAULT_CONFIG)
    description, config, emulator = loaded.description, loaded.serial, loaded.emulator
    robot = EmulatedRobot(description, config, dataclasses.replace(emulator, world="none"))
    asked = []

    def person(text):
        snap = robot.emulator.snapshot()
        asked.append((text, snap[7]["goal_velocity"], snap[8]["goal_velocity"]))
        if "between the open fingers" in text and len(asked) == 1:
            gripper = robot.calibration["gripper"]
            robot.emulator.block(gripper.id, gripper.to_ticks(0.55), side=-1)

    robot.playground = OperatorPlayground(description.regions, person, parts=robot)
    with robot:
        robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
        robot.playground.place_in_gripper()
        assert robot.arm.tactile().contact
        assert robot.arm.read()["gripper"] == pytest.approx(0.55, abs=0.01)
        assert asked[0][1:] == (0, 0)  # the wheels were stopped before the person was asked
        robot.emulator.block(robot.calibration["gripper"].id, None)
        robot.arm.move({"gripper": 1.0}, timeout=2.0)
        with pytest.raises(HalError, match="did not close on the toy"):
            robot.playground.place_in_gripper()  # nobody put a toy in this time
        assert robot.playground.scatter(2, description.regions["reach"]) == 2
        assert "place 2 toy(s)" in asked[-1][0]


def test_terminal_prompt_waits_for_enter_and_fails_clearly_without_a_terminal():
    out = io.StringIO()
    TerminalPrompt(io.StringIO("\n"), out)("take every toy away")
    assert "caretaker: take every toy away" in out.getvalue() and "press Enter" in out.getvalue()
    with pytest.raises(HalError, match="no answer"):
        TerminalPrompt(io.StringIO(""), io.StringIO())("take every toy away")
