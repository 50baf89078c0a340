"""The cameras render what the HAL camera model says, and the head at home sees the workspace."""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np
import pytest
import tomli_w

from backends.sim import DEFAULT_CONFIG
from robot_hal import Region
from robot_hal.configfile import read_robot_toml

from .helpers import ideal_robot, project, yellow_mask


@pytest.fixture(scope="module")
def robot():
    """Geometry of the render: the cameras add nothing (tests/sim/test_camera_noise.py tests that)."""
    bot = ideal_robot()
    with bot:
        assert bot.go_home()
        yield bot


def _blobs(image: np.ndarray) -> list[tuple[float, float, int]]:
    n, _, stats, centroids = cv2.connectedComponentsWithStats(yellow_mask(image).astype(np.uint8))
    return [(centroids[i][0], centroids[i][1], int(stats[i, cv2.CC_STAT_AREA])) for i in range(1, n)]


def _check_projections(robot, min_balls: int) -> int:
    """Every unoccluded ball's yellow blob is centred where the camera model projects the ball."""
    frame = robot.head.capture()
    model = robot.head.camera_model.left
    checked = 0
    for image, pose in zip((frame.left, frame.right), robot.oracle.camera_poses(), strict=True):
        blobs = _blobs(image)
        for toy in robot.oracle.toy_positions():
            u, v, depth = project(pose, model, toy)
            assert 0 <= u < model.width and 0 <= v < model.height, f"toy {toy} projects outside the image"
            nearest = min(blobs, key=lambda b: math.hypot(b[0] - u, b[1] - v))
            expected_area = math.pi * (model.fx * robot.config.toy_radius / depth) ** 2
            assert math.hypot(nearest[0] - u, nearest[1] - v) < 1.0, \
                f"toy {toy}: blob at {nearest[:2]}, model says ({u:.2f}, {v:.2f})"
            assert nearest[2] > 0.6 * expected_area
            checked += 1
    assert checked >= min_balls
    return checked


def test_balls_appear_where_the_camera_model_projects_them(fresh):
    robot = fresh
    robot.arm.move({"shoulder": robot.arm.specs["shoulder"].upper})  # the arm out of the line of sight
    reach, beyond = robot.playground.regions["reach"], robot.playground.regions["beyond_reach"]
    right_of_reach = Region(reach.r_min, reach.r_max, reach.bearing_min, 0.0)
    assert robot.playground.scatter(3, right_of_reach) == 3
    assert robot.playground.scatter(3, beyond) == 3
    robot.clock.sleep(0.2)
    _check_projections(robot, min_balls=12)


def test_projection_holds_at_another_resolution(tmp_path):
    text = tomli_w.dumps(read_robot_toml(DEFAULT_CONFIG))
    text = text.replace("width = 160\nheight = 120", "width = 96\nheight = 72")
    assert "width = 96" in text
    config = tmp_path / "small.toml"
    config.write_text(text)
    robot = ideal_robot(config)
    with robot:
        robot.go_home()
        robot.arm.move({"shoulder": robot.arm.specs["shoulder"].lower})
        robot.playground.place_toy(0.22, 0.1)
        robot.playground.place_toy(0.7, 0.15)
        robot.clock.sleep(0.1)
        assert robot.head.capture().left.shape == (72, 96, 3)
        _check_projections(robot, min_balls=4)


def test_nothing_but_toys_is_yellow(fresh):
    frame = fresh.head.capture()
    assert not yellow_mask(frame.left).any() and not yellow_mask(frame.right).any()
    fresh.playground.place_toy(0.6, 0.0)
    fresh.clock.sleep(0.1)
    frame = fresh.head.capture()
    toy_pixels = frame.left[yellow_mask(frame.left)]
    assert len(toy_pixels) > 10
    # The lit side of the ball is close to the toy colour (255, 220, 0).
    assert np.abs(toy_pixels.max(axis=0).astype(int) - (255, 220, 0)).max() < 40


def _in_view(robot, point, margin_px: float) -> bool:
    model = robot.head.camera_model.left
    for pose in robot.oracle.camera_poses():
        u, v, depth = project(pose, model, point)
        if depth <= 0 or not (margin_px <= u <= model.width - 1 - margin_px
                              and margin_px <= v <= model.height - 1 - margin_px):
            return False
    return True


def _ball_px(robot, point) -> float:
    """Radius (px) of a ball at ``point`` in the left image."""
    model = robot.head.camera_model.left
    return model.fx * robot.config.toy_radius / project(robot.oracle.camera_poses()[0], model, point)[2]


def test_home_pose_sees_the_whole_reach_and_beyond_reach_regions(fresh):
    robot = fresh
    radius = robot.config.toy_radius
    for name in ("reach", "beyond_reach"):
        region = robot.playground.regions[name]
        bearings = (region.bearing_min, 0.0, region.bearing_max)
        for r, b in itertools.product((region.r_min, region.r_max), bearings):
            ball = (r * math.cos(b), r * math.sin(b), radius)
            assert _in_view(robot, ball, _ball_px(robot, ball)), f"{name}: r={r}, bearing={b} out of view"


def test_home_pose_sees_the_ball_in_the_gripper_across_the_babbling_space(fresh):
    """Hand-eye babbling moves shoulder and elbow over their ranges with the wrist at home."""
    robot = fresh
    robot.playground.place_in_gripper()
    specs = robot.arm.specs
    poses = itertools.product(np.linspace(specs["shoulder"].lower, specs["shoulder"].upper, 4),
                              np.linspace(specs["elbow"].lower, specs["elbow"].upper, 4))
    for shoulder, elbow in poses:
        robot.arm.move({"shoulder": shoulder, "elbow": elbow})
        assert robot.oracle.holding(min_lift=0.0), f"ball lost at shoulder={shoulder:.2f}, elbow={elbow:.2f}"
        ball = robot.oracle.toy_positions()[0]
        assert _in_view(robot, ball, _ball_px(robot, ball)), f"out of view at {shoulder:.2f}, {elbow:.2f}"
        frame = robot.head.capture()
        for image, pose in zip((frame.left, frame.right), robot.oracle.camera_poses(), strict=True):
            u, v, _ = project(pose, robot.head.camera_model.left, ball)
            ys, xs = np.nonzero(yellow_mask(image))
            assert len(xs) > 5 and np.min(np.hypot(xs - u, ys - v)) < 3, \
                f"no yellow near the projected ball at shoulder={shoulder:.2f}, elbow={elbow:.2f}"


@pytest.mark.parametrize("bearing", [-0.35, 0.35])
def test_far_toys_can_be_fixated_within_head_limits(fresh, bearing):
    """Pan/tilt toward a beyond-reach toy stays inside the head limits and centres it in the image."""
    robot = fresh
    robot.playground.place_toy(1.0 * math.cos(bearing), 1.0 * math.sin(bearing))
    toy = robot.oracle.toy_positions()[0]
    left, right = robot.oracle.camera_poses()
    centre = (left[:3, 3] + right[:3, 3]) / 2
    direction = toy - centre
    pan = math.atan2(direction[1], direction[0])
    tilt = math.atan2(direction[2], math.hypot(direction[0], direction[1]))
    result = robot.head.move({"pan": pan, "tilt": tilt})
    assert result.reached and not result.command.clamped
    model = robot.head.camera_model.left
    u, v, _ = project(robot.oracle.camera_poses()[0], model, toy)
    assert abs(u - model.cx) < 8 and abs(v - model.cy) < 8


def test_painted_floor_is_the_rendered_floor_pixel_for_pixel(fresh):
    """The cameras hide the floor from TinyRenderer and paint it in (it is most of a frame's cost):
    the frames must be what rendering the floor gives, toys, arm and horizon included."""
    import pybullet as p

    from backends.sim import cameras

    robot = fresh
    world, renderer = robot.world, robot.head.renderer
    robot.playground.scatter(3, robot.playground.regions["reach"])
    robot.playground.scatter(3, robot.playground.regions["beyond_reach"])
    rng = np.random.default_rng(3)
    for k in range(5):
        if k == 4:  # near the floor's edge, looking out over it
            world.set_base_pose(world.floor_half[0] - 1.0, 2.0, 0.3)
        robot.head.move({"pan": rng.uniform(-0.6, 0.6), "tilt": rng.uniform(-1.1, -0.1)})
        robot.arm.move({"shoulder": rng.uniform(-0.7, 0.7), "elbow": rng.uniform(-0.7, 0.1)})
        pose = world.camera_poses()[0]
        painted = renderer.render_pose(pose)
        assert world.floor_shade is not None
        p.changeVisualShape(world.floor, -1, rgbaColor=(*world.config.floor_color, 1), physicsClientId=world.client)
        rendered, _ = cameras._render(world, renderer.width, renderer.height, cameras.view_matrix(pose),
                                      renderer.projection)
        world.floor_shade = None  # the next frame hides the floor again
        assert np.array_equal(painted, rendered)
