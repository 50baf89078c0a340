import pytest

from backends.memory import MemoryRobot
from devlearn.learning.constraints import ConstrainedRobot
from robot_hal import ConstraintError


@pytest.fixture
def body():
    with MemoryRobot.from_config() as robot:
        yield ConstrainedRobot(robot, lowest_resolution=(20, 15))


def test_everything_locked_at_birth(body):
    for joint in ("pan", "shoulder", "wrist"):
        group = body.head if joint == "pan" else body.arm
        with pytest.raises(ConstraintError, match=joint):
            group.command({joint: 0.1})
    with pytest.raises(ConstraintError, match="wheel"):
        body.base.drive({"m1": 1.0, "m2": 1.0})
    assert body.head.capture().resolution == (20, 15)
    assert body.head.camera_model.left.width == 20


def test_lifting_in_order_releases_each_part(body):
    body.lift("visual_resolution")
    assert body.head.capture().resolution == (160, 120)
    body.lift("eye_joint")
    assert body.head.move({"pan": 0.2}).reached
    body.lift("shoulder_elbow")
    assert body.arm.move({"shoulder": 0.3, "elbow": 0.4}).reached
    with pytest.raises(ConstraintError, match="wrist"):
        body.arm.move({"shoulder": 0.0, "wrist": 0.1})
    body.lift("wrist_gripper")
    body.arm.command({"wrist": 0.1})
    body.lift("wheel")
    assert body.base.drive({"m1": 0.5, "m2": 0.5}).reached
    assert body.lifted == ["visual_resolution", "eye_joint", "shoulder_elbow", "wrist_gripper", "wheel"]


def test_reads_pass_through(body):
    assert set(body.arm.read()) == {"shoulder", "elbow", "wrist", "gripper"}
    body.set_resolution((40, 30))
    assert body.head.capture().resolution == (40, 30)



def test_locks_are_the_stages_own():
    from devlearn.learning.constraints import LOCKS
    from devlearn.learning.lcas import STAGES

    assert LOCKS == {c.name: c.locks for c in STAGES}
    assert {"m1", "m2"} <= set(LOCKS["wheel"])


def test_touch_is_locked_until_the_toy_is_in_the_hand(body):
    with pytest.raises(ConstraintError, match="touch"):
        body.arm.tactile()
    body.lift("visual_resolution")
    body.lift("eye_joint")
    with pytest.raises(ConstraintError, match="touch"):
        body.arm.tactile()
    body.lift("shoulder_elbow")
    assert body.arm.tactile().contact is False


def test_a_locked_joint_is_held_at_its_fixed_angle_only_through_the_layer(body):
    body.lift("shoulder_elbow")
    assert body.hold_locked_at({"wrist": 0.5}).reached  # locked: the layer puts it there
    with pytest.raises(ConstraintError, match="not locked"):
        body.hold_locked_at({"shoulder": 0.1})
    with pytest.raises(ConstraintError, match="wrist"):
        body.arm.move({"wrist": 0.2})


def test_the_layer_forwards_explicitly_and_unwrapped_is_the_robot(body):
    assert not hasattr(body.arm, "_write_goals") and not hasattr(body.arm, "grasp_reflex")
    assert not hasattr(body, "oracle")
    assert body.unwrapped.arm.tactile().contact is False  # the escape hatch is the plain robot
    assert body.base.odometry().positions.keys() == {"m1", "m2"}
    body.base.stop()  # always allowed
    with pytest.raises(ValueError, match="unknown constraint"):
        body.lift("tail")
