"""The HAL contract, run against every backend that can run here. A new backend adds itself to
CONTRACT_BACKENDS (name -> config file or None); real hardware runs it with DEVLEARN_HARDWARE=1."""

import os
from pathlib import Path

import pytest

from robot_hal import LifecycleError, check_robot, create_robot

CONFIG = Path(__file__).resolve().parents[2] / "config"
CONTRACT_BACKENDS: dict[str, Path | None] = {"memory": None, "sim": None, "emulated": CONFIG / "emulated.toml"}
if os.environ.get("DEVLEARN_HARDWARE") == "1":
    CONTRACT_BACKENDS["serial"] = Path(os.environ.get("DEVLEARN_ROBOT_CONFIG", CONFIG / "robot.toml"))


@pytest.fixture(params=list(CONTRACT_BACKENDS), scope="module")
def robot(request):
    robot = create_robot(request.param, CONTRACT_BACKENDS[request.param], seed=0)
    with robot:
        yield robot


def test_conformance(robot):
    report = check_robot(robot)
    assert report.ok, "; ".join(f"{c.name}: {c.detail}" for c in report.failures)


def test_reading_and_capture_allowed_while_disabled(robot):
    robot.disable()
    try:
        assert set(robot.arm.read()) == set(robot.arm.names)
        assert robot.head.capture().left.ndim == 3
        with pytest.raises(LifecycleError):
            robot.base.set_velocity({"m1": 0.5})
        robot.base.stop()  # the safe action is always allowed
    finally:
        robot.enable()


def test_command_returns_what_was_sent(robot):
    spec = robot.arm.specs["elbow"]
    result = robot.arm.command({"elbow": spec.lower - 1.0})
    assert result.requested == {"elbow": spec.lower - 1.0}
    assert spec.lower <= result.sent["elbow"] <= spec.upper
    robot.arm.move({"elbow": spec.home})
