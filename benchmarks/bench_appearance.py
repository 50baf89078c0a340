"""Detection with the learned toy colour around the hue circle and at 0.6-1.5x the scene's
brightness, in the sim, against the fixed yellow window the profile used to configure.

For each toy hue and brightness: a fresh simulated robot is shown its toy in the hand (as at the
start of every run), then the caretaker puts the toy at ``--placements`` random spots of the reach
region, each with the distractor ball of the opposite hue beside it. A look succeeds when both
eyes find a blob within 3 px of where the toy really is (the oracle's position projected into
each camera: ground truth for scoring only). The reference is a fixed window around the toy's true
hue (what a person who knew the toy would configure). The arm is parked on the side away from the
toy. Writes docs/results/appearance.md.

    python -m benchmarks.bench_appearance [--placements 10] [--hues 12]
"""

from __future__ import annotations

import argparse
import colorsys
import dataclasses
import time

import numpy as np

from backends.sim import SimRobot
from backends.sim.config import load_config
from backends.sim.world import TOY_HUE_GAP, body_hue_gap
from benchmarks.results import publish, table
from devlearn.perception.appearance import AppearanceError, ToyAppearance
from devlearn.perception.vision import BallDetector

HIT_PX = 3.0
BRIGHTNESS = (0.6, 1.0, 1.5)


def projected(robot: SimRobot) -> list[tuple[float, float]]:
    """Where the (one) toy's centre is in each eye's image, from the ground truth."""
    world = robot.world
    toy = world.toy_world_positions()[0]
    cam = robot.head.camera_model
    out = []
    for pose, model in zip(world.camera_poses(), (cam.left, cam.right), strict=True):
        x, y, z = (np.linalg.inv(pose) @ np.append(toy, 1.0))[:3]
        out.append((model.cx + model.fx * x / z, model.cy + model.fy * y / z))
    return out


def hits(detector: BallDetector, frame, truth) -> bool:
    dets = (detector.detect(frame.left), detector.detect(frame.right))
    return all(d is not None and np.hypot(d.u - u, d.v - v) <= HIT_PX for d, (u, v) in zip(dets, truth, strict=True))


def trial(hue_deg: float, brightness: float, placements: int, seed: int) -> dict:
    loaded = load_config(None)
    description, config = loaded.description, loaded.sim
    rgb = colorsys.hsv_to_rgb(hue_deg / 360, 1.0, 1.0)
    config = dataclasses.replace(config, toy_color=rgb, toy_color_seeded=False, camera_brightness=brightness)
    robot = SimRobot(description, config, seed=seed)
    out = {"learned": 0, "true": 0, "window": 0, "placements": 0, "error": None}
    with robot:
        robot.go_home()
        before = robot.head.capture()
        robot.playground.place_in_gripper()
        after = robot.head.capture()
        try:
            model = ToyAppearance.learn([before.left, before.right], [after.left, after.right], min_pixels=12)
        except AppearanceError as e:
            out["error"] = str(e)
            model = None
        learned, window = BallDetector(colour=model) if model else None, BallDetector()
        true = BallDetector(colour=ToyAppearance(hue_deg / 2, 8 / 3, 100, 50))  # +-8 units, as the yellow box
        robot.playground.remove_toys()
        reach, shoulder = robot.playground.regions["reach"], robot.arm.specs["shoulder"]
        for _ in range(placements):
            robot.playground.remove_toys()
            if not robot.playground.scatter(1, reach):
                continue
            # The arm swings to the side away from the toy (shoulder and bearing are positive to the left).
            left = robot.oracle.toy_positions()[0][1] > 0
            robot.arm.move({"shoulder": shoulder.lower if left else shoulder.upper}, timeout=2.0)
            robot.clock.sleep(0.3)
            frame, truth = robot.head.capture(), projected(robot)
            if not all(0 <= u < frame.left.shape[1] and 0 <= v < frame.left.shape[0] for u, v in truth):
                continue  # behind the parked arm's side of the view: not a look either detector could make
            out["placements"] += 1
            out["learned"] += bool(learned and hits(learned, frame, truth))
            out["true"] += hits(true, frame, truth)
            out["window"] += hits(window, frame, truth)
    return out


def near_body(hue: float) -> bool:
    return body_hue_gap(hue) < TOY_HUE_GAP


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--placements", type=int, default=10)
    ap.add_argument("--hues", type=int, default=12)
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    rows, totals = [], {b: [0, 0, 0, 0] for b in BRIGHTNESS}  # learned, true window, yellow window, looks
    for i, hue in enumerate(np.arange(args.hues) * 360.0 / args.hues):
        cells = []
        for b in BRIGHTNESS:
            r = trial(float(hue), b, args.placements, seed=i)
            n = r["placements"]
            cells.append(f"{r['learned']}" + (" (not learned)" if r["error"] else "") + f" · {r['true']} · "
                         f"{r['window']} / {n}")
            if not near_body(hue):
                for k, key in enumerate(("learned", "true", "window")):
                    totals[b][k] += r[key]
                totals[b][3] += n
            print(f"hue {hue:5.1f} brightness {b}: learned {r['learned']}, true-hue window {r['true']}, "
                  f"yellow window {r['window']} of {n}"
                  + (f" ({r['error']})" if r["error"] else ""), flush=True)
        rows.append([f"{hue:.0f}" + (" (robot's colour)" if near_body(hue) else ""), *cells])
    summary = [[f"{b}x", *(f"{t[k]}/{t[3]} = {t[k] / max(t[3], 1):.1%}" for k in range(3))]
               for b, t in totals.items()]
    header = ["brightness", "learned colour", "true-hue window", "yellow window"]
    body = (f"Toy hue every {360 / args.hues:.0f} degrees, {args.placements} placements in the reach region per "
            f"hue and brightness, a distractor of the opposite hue beside each toy. A look is a hit when both "
            f"eyes find a blob within {HIT_PX:.0f} px of the true toy centre. Each cell: hits of the learned "
            f"colour · of a window around the true hue · of the yellow window / looks. "
            f"Wall time {time.monotonic() - t0:.0f} s.\n\n"
            + table(["toy hue (deg)", *(f"{b}x brightness" for b in BRIGHTNESS)], rows)
            + f"\n\nOver the hues the sim's seeded toys use (at least {TOY_HUE_GAP:.0f} degrees from the "
            f"robot's own blue and red):\n\n" + table(header, summary) + "\n")
    print(body)
    publish("appearance", "Learned toy colour: detection around the hue circle", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
