"""Speed of the PyBullet backend through the HAL, next to raw PyBullet doing the same work.

Run: python -m benchmarks.bench_sim [--seconds S]   (not a test; prints its table and publishes it
to docs/results/sim-speed.md)
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pybullet as p

from backends.sim import SimRobot
from backends.sim.cameras import LIGHT_DIRECTION
from benchmarks.results import publish, table


def rate(fn, seconds: float) -> float:
    """Calls per wall second of ``fn`` over about ``seconds``."""
    fn()  # warm up
    n, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        fn()
        n += 1
    return n / elapsed


def paired_rates(hal, raw, seconds: float) -> tuple[float, float]:
    """Rates of two functions called alternately, one call each per round, so load from other
    processes and the scene's evolution hit both alike (timing them in turn biases the ratio by 10%)."""
    hal(), raw()  # warm up
    spent_hal = spent_raw = 0.0
    n = 0
    while spent_hal + spent_raw < seconds:
        start = time.perf_counter()
        hal()
        middle = time.perf_counter()
        raw()
        spent_hal += middle - start
        spent_raw += time.perf_counter() - middle
        n += 1
    return n / spent_hal, n / spent_raw


def make_robot(seed: int = 0) -> SimRobot:
    robot = SimRobot.from_config(seed=seed)
    robot.connect()
    robot.enable()
    robot.go_home()
    robot.playground.scatter(3, robot.playground.regions["reach"])
    robot.playground.scatter(3, robot.playground.regions["beyond_reach"])
    return robot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.5, help="wall time per measurement")
    args = parser.parse_args()
    t = args.seconds
    robot = make_robot()
    world, cid = robot.world, robot.world.client
    cam = robot.head.camera_model.left
    rows: list[tuple[str, str, str, str]] = []

    # -- physics --------------------------------------------------------------------------------
    chunk = 48  # 0.2 s simulated per call, through the clock (deadman serviced) or raw stepSimulation

    def raw_steps() -> None:
        for _ in range(chunk):
            p.stepSimulation(physicsClientId=cid)
        world.steps += chunk

    def hal_steps() -> None:
        robot.clock.sleep(chunk * robot.config.timestep)

    hal, raw = paired_rates(hal_steps, raw_steps, t)
    rows.append(("physics steps/s (robot + 6 toys)", f"{hal * chunk:,.0f}", f"{raw * chunk:,.0f}",
                 f"{hal / raw:.2f}"))

    # -- stereo capture -------------------------------------------------------------------------
    renderer = robot.head.renderer
    left_pose, right_pose = world.camera_poses()
    # The raw side renders the same two views from matrices computed once (the HAL recomputes the
    # camera poses from the head's link state on every capture).
    views = [p.computeViewMatrix(pose[:3, 3].tolist(), (pose[:3, 3] + pose[:3, 2]).tolist(),
                                 (-pose[:3, 1]).tolist()) for pose in (left_pose, right_pose)]

    robot.head.capture()  # the HAL's cameras take the floor's colour and hide it on their first frame
    floor_rgba = (*world.config.floor_color, 1.0)

    def raw_capture() -> None:
        # Raw PyBullet draws the floor; the HAL's cameras hide it and paint it in (cameras.FloorPainter).
        p.changeVisualShape(world.floor, -1, rgbaColor=floor_rgba, physicsClientId=cid)
        for view in views:
            p.getCameraImage(cam.width, cam.height, view, renderer.projection, shadow=0,
                             lightDirection=LIGHT_DIRECTION, renderer=p.ER_TINY_RENDERER,
                             flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=cid)
        p.changeVisualShape(world.floor, -1, rgbaColor=(0, 0, 0, 0), physicsClientId=cid)

    hal_caps, raw_caps = paired_rates(robot.head.capture, raw_capture, t)
    rows.append((f"stereo captures/s ({cam.width}x{cam.height})", f"{hal_caps:,.1f}", f"{raw_caps:,.1f}",
                 f"{hal_caps / raw_caps:.2f}"))

    # -- arm move to settle ---------------------------------------------------------------------
    poses = [{"shoulder": 0.5, "elbow": -0.6, "wrist": 1.2}, {"shoulder": -0.5, "elbow": 0.0, "wrist": 0.6}]
    sim_s, wall_s = [], []
    for i in range(10):
        start = time.perf_counter()
        result = robot.arm.move(poses[i % 2])
        wall_s.append(time.perf_counter() - start)
        sim_s.append(result.elapsed_s)
        assert result.reached
    joints = [world.joint[n] for n in ("shoulder", "elbow", "wrist")]
    raw_sim, raw_wall = [], []
    for i in range(10):
        goal = list(poses[i % 2].values())
        start, steps = time.perf_counter(), 0
        for j, q in zip(joints, goal, strict=True):
            p.setJointMotorControl2(world.robot, j, p.POSITION_CONTROL, targetPosition=q,
                                    force=robot.config.arm_torque, maxVelocity=2.0,
                                    positionGain=robot.config.servo_gain, physicsClientId=cid)
        while True:  # the same settle test as the HAL: within 0.01 rad, checked every 0.02 s
            for _ in range(5):
                p.stepSimulation(physicsClientId=cid)
            steps += 5
            states = p.getJointStates(world.robot, joints, physicsClientId=cid)
            if all(abs(s[0] - q) <= 0.01 for s, q in zip(states, goal, strict=True)):
                break
        raw_wall.append(time.perf_counter() - start)
        raw_sim.append(steps * robot.config.timestep)
        world.steps += steps  # keep the robot's clock in step with the physics it did not drive
    rows.append(("arm move settle, simulated s", f"{np.mean(sim_s):.3f}", f"{np.mean(raw_sim):.3f}",
                 f"{np.mean(sim_s) / np.mean(raw_sim):.2f}"))
    rows.append(("arm move settle, wall ms", f"{1e3 * np.mean(wall_s):.2f}", f"{1e3 * np.mean(raw_wall):.2f}",
                 f"{np.mean(wall_s) / np.mean(raw_wall):.2f}"))

    # -- one babbling sample: ball in hand, arm move, three stereo captures ---------------------
    robot.playground.reset()
    robot.go_home()
    robot.playground.place_in_gripper()
    rng = np.random.default_rng(0)
    specs = robot.arm.specs
    sample_wall, sample_sim = [], []
    for _ in range(30):
        target = {n: rng.uniform(specs[n].lower, specs[n].upper) for n in ("shoulder", "elbow")}
        start, sim0 = time.perf_counter(), robot.clock.now()
        robot.arm.move(target)
        for _ in range(3):
            robot.head.capture()
        sample_wall.append(time.perf_counter() - start)
        sample_sim.append(robot.clock.now() - sim0)
    held = robot.oracle.holding(min_lift=0.0)
    held_steps = rate(hal_steps, t / 3) * chunk
    rows.append(("physics steps/s, ball held in the gripper", f"{held_steps:,.0f}", "", ""))
    rows.append(("babbling sample (move + 3 captures), wall ms", f"{1e3 * np.mean(sample_wall):.1f}", "", ""))
    rows.append(("babbling sample, simulated s", f"{np.mean(sample_sim):.3f}", "", ""))
    robot.close()

    note = ("HAL/raw divides rates for rates (1.00 = no overhead, higher is better) and times for times "
            f"(1.00 = no overhead, lower is better). Ball still held after 30 babbling moves: {held}. "
            f"{t:g} s of wall time per measurement, HAL and raw calls interleaved.")
    body = table(("measure", "HAL", "raw PyBullet", "HAL/raw"), rows)
    print(body + "\n" + note)
    publish("sim-speed", "Simulation speed through the HAL", body + "\n\n" + note)

if __name__ == "__main__":
    main()
