"""The 3-D scene's geometry against the simulator: the grasp point the sink computes from arm joints
(the learner's estimate of a toy) is where the simulated hand really is."""

import numpy as np
import pytest

from backends.sim import SimRobot
from devlearn.recording.rerun_sink import RerunSink


@pytest.fixture(scope="module")
def robot():
    with SimRobot.from_config(seed=3) as r:
        yield r


@pytest.mark.parametrize("joints", [{"shoulder": 0.0, "elbow": 0.0, "wrist": 0.0},
                                    {"shoulder": 0.4, "elbow": -0.6, "wrist": 1.1},
                                    {"shoulder": -0.7, "elbow": -1.2, "wrist": 0.5}])
def test_the_grasp_point_from_joints_is_the_simulated_hands(robot, joints, tmp_path):
    robot.arm.move(joints, timeout=5.0, tolerance=0.002)
    sink = RerunSink("save", path=tmp_path / "s.rrd")
    try:
        sink.describe_robot(robot)
        estimate = sink.grasp_point(robot.arm.read())  # in the URDF root, the wheel axle
    finally:
        sink.close()
    on_floor = estimate + [0, 0, robot.description.wheel_radius]  # the oracle's base frame is on the floor
    assert np.linalg.norm(on_floor - robot.oracle.gripper_position()) < 0.005
