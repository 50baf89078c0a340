"""The sim's toys: a hue of each seed's own, away from the robot's colours, and a distractor of the
opposite hue that the cameras see, nothing touches, and the learned colour ignores."""

from __future__ import annotations

import colorsys
import dataclasses

import numpy as np

from backends.sim import SimRobot
from backends.sim.config import load_config
from backends.sim.world import BODY_HUES, TOY_HUE_GAP, toy_colors
from devlearn.perception.appearance import ToyAppearance
from devlearn.perception.vision import BallDetector


def hue_deg(rgb) -> float:
    return colorsys.rgb_to_hsv(*rgb)[0] * 360


def test_seeded_toy_hues_spread_over_the_circle_away_from_the_robots_colours():
    config = load_config(None).sim
    hues = [hue_deg(toy_colors(config, seed)[0]) for seed in range(40)]
    assert len({round(h) for h in hues}) > 30
    assert max(hues) - min(hues) > 250
    for h in hues:
        assert all(min(abs(h - b) % 360, 360 - abs(h - b) % 360) >= TOY_HUE_GAP - 1e-6 for b in BODY_HUES)
    toy, distractor = toy_colors(config, 7)
    assert abs((hue_deg(distractor) - hue_deg(toy)) % 360 - 180) < 1e-6
    fixed = dataclasses.replace(config, toy_color_seeded=False)
    same = colorsys.hsv_to_rgb(*colorsys.rgb_to_hsv(*config.toy_color))
    assert toy_colors(fixed, 7)[0] == toy_colors(fixed, 8)[0] == same


def test_the_learned_colour_finds_the_toy_and_not_the_distractor_beside_it():
    robot = SimRobot.from_config(None, seed=3)
    with robot:
        robot.go_home()
        before = robot.head.capture()
        robot.playground.place_in_gripper()
        after = robot.head.capture()
        model = ToyAppearance.learn([before.left, before.right], [after.left, after.right], min_pixels=12)
        assert abs((2 * model.hue - hue_deg(robot.world.toy_color) + 180) % 360 - 180) < 6
        robot.playground.remove_toys()
        robot.arm.move({"shoulder": robot.arm.specs["shoulder"].upper}, timeout=2.0)
        robot.playground.place_toy(0.26, -0.08)
        assert len(robot.world.distractors) == 1 and len(robot.oracle.toy_positions()) == 1
        robot.clock.sleep(0.3)
        frame = robot.head.capture()
        # The distractor is in view: a window around its hue finds it, apart from the toy.
        other = BallDetector(colour=ToyAppearance(hue_deg(robot.world.distractor_color) / 2, 3, 100, 50))
        toy, seen = BallDetector(colour=model).detect(frame.right), other.detect(frame.right)
        assert toy is not None and seen is not None and abs(toy.u - seen.u) > 8
        # Nothing touches it: it has no collision shape, and the toy stays where it was put.
        assert np.allclose(robot.oracle.toy_positions()[0][:2], (0.26, -0.08), atol=0.01)
        robot.playground.remove_toys()
        assert robot.world.distractors == []
