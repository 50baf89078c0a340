"""check_robot is made of small named checks, each of which can run, and fail, on its own."""

from backends.memory import MemoryRobot
from robot_hal import check_robot
from robot_hal.check import CHECKS, check_clamp_reported, check_tactile, run_check


def test_each_check_is_named_documented_and_runs_alone():
    assert len({name for name, _ in CHECKS}) == len(CHECKS)
    assert all(fn.__name__.startswith("check_") and fn.__doc__ for _, fn in CHECKS)
    with MemoryRobot.from_config() as robot:
        assert run_check(robot, "tactile", check_tactile).detail == "contact=False"


def test_a_clamp_that_is_not_counted_fails_its_check():
    with MemoryRobot.from_config() as robot:
        robot.counters.count_clamps = lambda clamps: None  # a backend that loses its safety counts
        result = run_check(robot, "clamp reported", check_clamp_reported)
    assert not result.passed and result.detail == "the clamp was not counted"


def test_a_failing_check_is_reported_and_the_others_still_run():
    def broken(robot, tolerance):
        raise RuntimeError("boom")

    with MemoryRobot.from_config() as robot:
        report = check_robot(robot, checks=[("broken", broken), ("tactile", check_tactile)])
    assert [c.passed for c in report.checks] == [False, True]
    assert report.failures[0].detail == "RuntimeError: boom" and report.summary() == "1/2 checks passed"
