import numpy as np
import pytest

from devlearn.recording.telemetry import MemorySink, NullSink, Sink
from robot_hal import StereoFrame


def _frame():
    img = np.zeros((15, 20, 3), np.uint8)
    return StereoFrame(img, img, 1.0, 1.0, {"pan": 0.1, "tilt": -0.2})


def test_null_sink_accepts_everything():
    with NullSink() as s:
        s.set_time(0.5, 3)
        s.log_stereo(_frame(), (None, None))
        s.log_joints("arm", {"shoulder": 0.1})
        s.log_scalar("a/b", 1.0)
        s.log_event("x")
        s.log_points("p", np.zeros((2, 3)))
        s.log_grasp({"success": True})
        s.log_robot_model("robot.urdf")
        s.log_robot_pose({"pan": 0.0})
    assert isinstance(s, Sink)


def test_memory_sink_records_calls_with_time():
    s = MemorySink()
    s.log_event("before time")
    s.set_time(1.25, 7)
    s.log_scalar("train/R1/mae", 0.5)
    s.log_event("stage x saturated", level="WARN")
    pts = np.ones((4, 3))
    s.log_points("visual/P", pts)
    pts[:] = 0  # the sink keeps its own copy
    s.log_joints("head", {"pan": 0.0, "tilt": 0.1})
    assert s.records[0].sim_s is None and s.records[1].sim_s == 1.25 and s.records[1].step == 7
    assert s.scalars("train/R1/mae") == [0.5]
    assert s.events() == ["before time", "stage x saturated"]
    assert s.of("event")[1].args[1] == "WARN"
    np.testing.assert_array_equal(s.of("points")[0].args[1], np.ones((4, 3)))
    s.close()
    with pytest.raises(RuntimeError, match="after close"):
        s.log_scalar("x", 1.0)
