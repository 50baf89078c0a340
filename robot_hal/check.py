"""``check_robot(robot)``: a conformance check any backend, simulated or real, can be put through
(Gymnasium's ``check_env`` is the model). It moves the head a little and the wheels briefly.

Each check is a small named function ``check_*(robot, tolerance) -> detail`` that raises
``AssertionError`` saying what is wrong; :data:`CHECKS` lists them in the order they run, and a
backend's own tests can run any one of them alone."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from robot_hal.errors import CommandError, LifecycleError
from robot_hal.robot import Robot
from robot_hal.types import ARM_JOINTS, HEAD_JOINTS, WHEELS, StereoFrame, TactileReading, WheelOdometry


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str = ""


@dataclass
class ConformanceReport:
    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.passed]

    def summary(self) -> str:
        return f"{sum(c.passed for c in self.checks)}/{len(self.checks)} checks passed"


def check_joint_names(robot: Robot, tolerance: float) -> str:
    """The head, arm and wheels have the HAL's joint names, in order, and ``limits`` holds all eight."""
    assert robot.head.names == HEAD_JOINTS, f"head joints {robot.head.names}, expected {HEAD_JOINTS}"
    assert robot.arm.names == ARM_JOINTS, f"arm joints {robot.arm.names}, expected {ARM_JOINTS}"
    assert robot.base.names == WHEELS, f"wheels {robot.base.names}, expected {WHEELS}"
    assert len(robot.limits) == 8, f"{len(robot.limits)} joints in limits, expected 8"
    return "8 joints: " + ", ".join(robot.limits)


def check_lifecycle(robot: Robot, tolerance: float) -> str:
    """A disabled robot refuses commands; ``enable()`` makes it accept them again."""
    robot.disable()
    try:
        robot.arm.command({"shoulder": robot.arm.specs["shoulder"].home})
    except LifecycleError:
        pass
    else:
        raise AssertionError("a command while disabled was accepted")
    robot.enable()
    assert robot.state == "enabled", f"state {robot.state} after enable()"
    return "commands refused until enable()"


def check_readings_in_limits(robot: Robot, tolerance: float) -> str:
    """Every head and arm joint reads within its limits (give or take ``tolerance`` rad)."""
    for group in (robot.head, robot.arm):
        for name, q in group.read().items():
            spec = group.specs[name]
            assert spec.lower - tolerance <= q <= spec.upper + tolerance, \
                f"{name} reads {q:.3f}, outside [{spec.lower}, {spec.upper}]"
    return ""


def check_home_pose(robot: Robot, tolerance: float) -> str:
    """``go_home()`` reaches the home pose within 5 s."""
    assert robot.go_home(timeout=5.0), "did not reach the home pose within 5 s"
    return ""


def check_clamp_reported(robot: Robot, tolerance: float) -> str:
    """A target beyond a limit is clamped, reported in the result, counted, and not exceeded."""
    spec = robot.head.specs["pan"]
    before = robot.counters.clamps.get("pan", 0)
    result = robot.head.command({"pan": spec.upper + 1.0})
    assert result.clamped, "a command beyond the limit was not reported as clamped"
    assert result.sent["pan"] <= spec.upper + 1e-9, f"sent {result.sent['pan']} beyond upper {spec.upper}"
    assert robot.counters.clamps.get("pan", 0) > before, "the clamp was not counted"
    robot.clock.sleep(0.3)
    q = robot.head.read()["pan"]
    assert q <= spec.upper + tolerance, f"pan moved to {q}, beyond upper {spec.upper}"
    robot.head.move({"pan": spec.home})
    return f"pan {spec.upper + 1.0:.2f} -> sent {result.sent['pan']:.2f}"


def check_bad_commands_refused(robot: Robot, tolerance: float) -> str:
    """An unknown joint, a NaN and a non-number are refused with ``CommandError``."""
    for bad in ({"nose": 0.0}, {"pan": math.nan}, {"pan": "left"}):
        try:
            robot.head.command(bad)  # type: ignore[arg-type]
        except CommandError:
            continue
        raise AssertionError(f"{bad} was accepted")
    return "unknown joint, NaN and non-number refused"


def check_stereo_capture(robot: Robot, tolerance: float) -> str:
    """``capture()`` gives two uint8 RGB images of the camera model's size and the head state."""
    frame = robot.head.capture()
    assert isinstance(frame, StereoFrame), f"capture() returned {type(frame).__name__}"
    model = robot.head.camera_model.left
    for side in (frame.left, frame.right):
        assert isinstance(side, np.ndarray) and side.dtype == np.uint8, "images must be uint8 arrays"
        assert side.shape == (model.height, model.width, 3), \
            f"image {side.shape}, camera model says {(model.height, model.width, 3)}"
    assert set(frame.head) == set(HEAD_JOINTS), f"frame head state has {sorted(frame.head)}"
    return f"{model.width}x{model.height}, baseline {robot.head.camera_model.baseline:.3f} m"


def check_tactile(robot: Robot, tolerance: float) -> str:
    """``tactile()`` returns a ``TactileReading``."""
    reading = robot.arm.tactile()
    assert isinstance(reading, TactileReading), f"tactile() returned {type(reading).__name__}"
    return f"contact={reading.contact}"


def check_wheel_limits_and_stop(robot: Robot, tolerance: float) -> str:
    """A wheel velocity beyond its limit is clamped; ``stop()`` brings both wheels to rest."""
    spec = robot.base.specs["m1"]
    result = robot.base.set_velocity({"m1": spec.upper * 2, "m2": 0.0})
    assert result.clamped and result.sent["m1"] <= spec.upper, "wheel velocity beyond limit not clamped"
    robot.base.stop()
    robot.clock.sleep(0.3)
    odo = robot.base.odometry()
    assert isinstance(odo, WheelOdometry)
    assert all(abs(v) < 0.05 for v in odo.velocities.values()), f"wheels still turning: {odo.velocities}"
    return ""


def check_wheel_deadman(robot: Robot, tolerance: float) -> str:
    """Wheels whose velocity commands stopped coming stop by themselves within ``deadman_s``."""
    robot.base.set_velocity({"m1": 1.0, "m2": 1.0})
    robot.clock.sleep(robot.base.deadman_s + 0.3)
    odo = robot.base.odometry()
    assert all(abs(v) < 0.05 for v in odo.velocities.values()), \
        f"wheels still turning {robot.base.deadman_s + 0.3:.2f} s after the last command: {odo.velocities}"
    return f"stopped within {robot.base.deadman_s:.2f} s"


def check_playground_regions(robot: Robot, tolerance: float) -> str:
    """The playground names at least the regions ``reach`` and ``beyond_reach``."""
    regions = robot.playground.regions
    missing = {"reach", "beyond_reach"} - set(regions)
    assert not missing, f"playground lacks regions {sorted(missing)}"
    return ", ".join(regions)


RobotCheck = Callable[[Robot, float], str]

# (name, check) in the order they run: the lifecycle first, motion after the pose is known.
CHECKS: tuple[tuple[str, RobotCheck], ...] = (
    ("joint names", check_joint_names),
    ("lifecycle", check_lifecycle),
    ("readings in limits", check_readings_in_limits),
    ("home pose", check_home_pose),
    ("clamp reported", check_clamp_reported),
    ("bad commands refused", check_bad_commands_refused),
    ("stereo capture", check_stereo_capture),
    ("tactile", check_tactile),
    ("wheel limits and stop", check_wheel_limits_and_stop),
    ("wheel deadman", check_wheel_deadman),
    ("playground regions", check_playground_regions),
)


def run_check(robot: Robot, name: str, check: RobotCheck, tolerance: float = 0.02) -> Check:
    """One check's outcome: passed with its detail, or failed with what went wrong. Never raises."""
    try:
        return Check(name, True, check(robot, tolerance) or "")
    except AssertionError as e:
        return Check(name, False, str(e) or "assertion failed")
    except Exception as e:  # noqa: BLE001 - a checker reports, it does not crash
        return Check(name, False, f"{type(e).__name__}: {e}")


def check_robot(robot: Robot, tolerance: float = 0.02,
                checks: Sequence[tuple[str, RobotCheck]] = CHECKS) -> ConformanceReport:
    """Run every check (or the ``checks`` given) on the robot, connecting it first; leaves it
    enabled with the wheels stopped. Never raises for a failed check."""
    robot.connect()
    report = ConformanceReport([run_check(robot, name, check, tolerance) for name, check in checks])
    robot.base.stop()
    return report
