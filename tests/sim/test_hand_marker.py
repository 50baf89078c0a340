"""The hand marker in the sim: painted the description's colour, seen by both eyes at the home pose,
hidden for a robot described without one, and refused when the description moves it off the model."""

from __future__ import annotations

import dataclasses

import pytest

from backends.sim import SimRobot
from backends.sim.config import load_config
from devlearn.learning.hand import configured_colour
from devlearn.perception.vision import BallDetector
from robot_hal import HalConnectionError, HandMarker


def marker_seen(description) -> list:
    config = load_config(None)
    robot = SimRobot(description, config.sim, seed=1)
    with robot:
        robot.go_home()
        frame = robot.head.capture()
        point = robot.world.marker_point()
    detector = BallDetector(colour=configured_colour(HandMarker()))
    return [detector.detect(image) for image in (frame.left, frame.right)], point


def test_the_marker_is_seen_by_both_eyes_at_the_home_pose():
    (left, right), point = marker_seen(load_config(None).description)
    assert left is not None and right is not None and min(left.area, right.area) > 20
    assert left.u > right.u, "nearer than infinity: the left eye sees it further right"
    assert point is not None and point[2] > 0.1


def test_a_robot_described_without_a_marker_shows_none():
    description = dataclasses.replace(load_config(None).description, marker=None)
    (left, right), point = marker_seen(description)
    assert left is None and right is None and point is None


def test_a_description_that_moves_the_marker_off_the_model_is_refused():
    base = load_config(None).description
    moved = dataclasses.replace(base, marker=dataclasses.replace(base.marker, position=(0.05, 0.07, 0.0)))
    with pytest.raises(HalConnectionError, match=r"robot.marker radius 0.02 at \[0.05, 0.07, 0.0\] is not the "
                                                  r"model's \(0.02 at \[0.12, 0.07, 0.0\]\)"):
        marker_seen(moved)
