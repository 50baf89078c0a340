"""Can the eyes see the toy and the hand while the hand closes in? The prerequisites of a visual
servo of hand to toy (issue 13, item 4), measured in the sim.

With a finished run's R1 (``--run``; without it, a quick-profile run is made first):

1. The caretaker puts a toy at ``--placements`` random spots of the reach region; the robot
   fixates it as a grasp does, moves the open hand above R1's grasp pose, then down to it, and
   looks at each pose. Counts how often the toy is found in both eyes, in one, in neither, and the
   pixels of the fingers' red in each eye (the one part of the hand a servo could find by colour:
   the robot's own red; the palm is grey like the floor).
2. ``--pickups`` near-body tries as the stage plays them: the toy is put down, looked at, and picked
   up at the very joints that put it down, a pose known to be right. Before closing, the fingers'
   visual position (their red pixels' centroid in each eye, as a fixation reads a toy) minus the
   toy's: a servo can only steer the hand to the toy if that offset is steadier than R1's error.

Writes docs/results/grasp-view.md.

    python -m benchmarks.bench_grasp_view [--run RUN] [--placements 20] [--pickups 25]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks.results import publish, table
from devlearn.learning import skills, stages
from devlearn.learning.curriculum import Curriculum, RunSpec
from devlearn.perception.look import Look, retinal_offset
from devlearn.perception.vision import BallDetector, HsvWindow
from devlearn.recording.telemetry import NullSink
from devlearn.runs.folder import read_run_config, saved_robot_path
from robot_hal import create_robot

ROOT = Path(__file__).resolve().parents[1]


POSES = ("above", "before closing")
# The fingers' red (robot.urdf "finger", hue 0) wraps around OpenCV's hue circle: two windows.
FINGER_RED = (HsvWindow((0, 120, 50), (8, 255, 255)), HsvWindow((172, 120, 50), (179, 255, 255)))
# Fewest red pixels in an eye to take a centroid from.
MIN_FINGER_PIXELS = 4


def finger_mask(image) -> np.ndarray:
    """The fingers' red pixels, before any cleaning: what a hand detector could use."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    return np.logical_or(*(w.mask(hsv) > 0 for w in FINGER_RED))


def session(run: Path, seed_offset: int):
    """The robot and learner of a finished run, on a world of its own."""
    saved, cfg = read_run_config(run, "--run")
    robot = create_robot(saved["backend"], saved_robot_path(saved, run, "--run"), seed=saved["seed"] + seed_offset)
    curriculum = Curriculum(robot, cfg, RunSpec.from_saved(saved), run, NullSink(), saved["fingerprint"])
    curriculum.restore(world=False)
    return robot, curriculum.learner


def measure_view(run: Path, placements: int) -> tuple[dict[str, list[int]], dict[str, list[int]], float]:
    """Per pose: how often the toy is in both eyes, one, neither; each look's fewer of the two eyes'
    finger-red pixel counts; and the detector's smallest blob at the looks' resolution."""
    robot, learner = session(run, 77)
    wait = learner.cfg.timing.arm_move_s
    seen = {pose: [0, 0, 0] for pose in POSES}  # both eyes, one, none
    fingers: dict[str, list[int]] = {pose: [] for pose in POSES}
    with robot:
        skills.learn_toy_appearance(learner)
        reach, done = robot.playground.regions["reach"], 0
        while done < placements:
            robot.playground.remove_toys()
            robot.playground.scatter(1, reach)
            robot.clock.sleep(0.3)
            fix = skills.find_toy(learner)
            fix = skills.clear_view(learner, fix) if fix.ok else fix
            if not fix.ok:
                continue
            done += 1
            q = learner.joints.denormalise(learner.r1.predict(learner.visual.normalise(fix.P)[None])[0])
            q = skills.hand_above(learner, q)  # as a grasp goes
            for pose in POSES:
                if pose == "before closing":
                    learner.body.arm.move(q, timeout=wait)
                look = learner.eyes.look()
                seen[pose][2 - (look.left is not None) - (look.right is not None)] += 1
                fingers[pose].append(int(min(finger_mask(look.frame.left).sum(), finger_mask(look.frame.right).sum())))
                height, width = look.frame.left.shape[:2]
            skills.park_arm(learner)
    return seen, fingers, BallDetector().min_area_for(width, height)


def fingers_position(learner) -> np.ndarray | None:
    """P of the fingers as the eyes look now: their red centroid in each eye, read as a fixation
    reads a toy (Eyes.visual_position)."""
    look = learner.eyes.look()
    cam = learner.eyes.head.camera_model
    centres = []
    for image in (look.frame.left, look.frame.right):
        v, u = np.nonzero(finger_mask(image))
        if len(u) < MIN_FINGER_PIXELS:
            return None
        centres.append((u.mean(), v.mean()))
    eyes = tuple(retinal_offset(u, v, c) for (u, v), c in zip(centres, (cam.left, cam.right), strict=True))
    disparity = (centres[0][0] - centres[1][0]) / cam.left.fx
    return learner.eyes.visual_position(Look(look.frame, None, None, np.mean(eyes, axis=0), disparity, eyes))


def measure_offset(run: Path, pickups: int) -> tuple[np.ndarray, int]:
    """Normalised P of the fingers minus the toy's, before closing on pick-ups that held the toy,
    and how many pick-ups held it."""
    robot, learner = session(run, 5)
    wait = learner.cfg.timing.arm_move_s
    seen: dict[str, np.ndarray | None] = {}
    grasp = stages.grasp_at

    def looking_grasp(learner_, q, game="simple"):
        learner_.body.arm.move(skills.hand_above(learner_, q), timeout=wait)
        seen["fingers"] = fingers_position(learner_)
        return grasp(learner_, q, game)

    offsets, held = [], 0
    stages.grasp_at = looking_grasp
    try:
        with robot:
            skills.learn_toy_appearance(learner)
            stage = stages.NearBodyStage(learner)
            stage.prepare()
            stage.grip_toy()
            for _ in range(pickups):
                seen.clear()
                result = stage.sample()
                if isinstance(result, str):
                    continue
                held += 1
                if seen.get("fingers") is not None:
                    offsets.append(learner.visual.normalise(seen["fingers"]) - learner.visual.normalise(result[0]))
    finally:
        stages.grasp_at = grasp
    return np.array(offsets).reshape(-1, 3), held


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a finished run folder (default: make a quick-profile run, seed 0)")
    ap.add_argument("--placements", type=int, default=20)
    ap.add_argument("--pickups", type=int, default=25)
    args = ap.parse_args(argv)
    run = args.run
    if run is None:
        run = Path(tempfile.mkdtemp(prefix="grasp-view-")) / "run"
        subprocess.run([sys.executable, "-m", "devlearn", "--backend", "sim", "--profile", "quick", "--seed", "0",
                        "--rerun", "off", "--out", str(run)], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    seen, fingers, least = measure_view(run, args.placements)
    offsets, held = measure_offset(run, args.pickups)
    saved, _ = read_run_config(run, "--run")
    report = (run / "report.json").read_text()
    r1_error = json.loads(report)["networks"]["R1"]["test_error"]
    view_rows = [[pose, *seen[pose], f"{np.median(fingers[pose]):.0f}", sum(n >= least for n in fingers[pose])]
                 for pose in POSES]
    axes = ("pan", "tilt", "disparity")
    offset_rows = [[axis, f"{offsets[:, i].mean():+.4f}", f"{offsets[:, i].std():.4f}"]
                   for i, axis in enumerate(axes)] if len(offsets) else []
    source = f"run `{args.run}`" if args.run else "a fresh run"
    body = (f"R1 of {source} ({saved['learner']['profile']} profile, seed {saved['seed']}; R1 test error "
            f"{r1_error:.4f} in the same normalised units as below).\n\n"
            f"### The toy and the fingers in view\n\n{args.placements} placements in the reach region. The hand moves "
            "open to the pose above R1's grasp pose, then down to it; the eyes look at each.\n\n"
            + table(["pose", "toy in both eyes", "in one eye", "in neither",
                     "finger pixels in the eye that sees fewer (median)",
                     f"looks with at least {least:.0f} in both (the detector's smallest blob)"], view_rows)
            + "\n\nThe upper arm runs from the shoulder below the head toward the toy, between the eyes and what "
              "the hand reaches for. The fingers are the one part of the hand a servo could find by colour (the "
              "robot's own red; the palm is grey).\n\n"
            f"### Where the fingers appear at a grasp known to be right\n\n{args.pickups} near-body tries as the "
            f"stage plays them; {held} pick-ups (at the joints that put the toy down) held it, and in {len(offsets)} "
            f"of those both eyes had at least {MIN_FINGER_PIXELS} red pixels before closing. The fingers' visual "
            "position minus the toy's (normalised visual space):\n\n"
            + (table(["axis", "mean", "std"], offset_rows) if offset_rows else "(none seen)\n")
            + "\n\nA servo steers the hand until the fingers appear where the toy is plus this offset, so the offset's "
              "spread is the servo's own error, to compare with R1's.\n")
    print(body)
    publish("grasp-view", "Can the eyes see the toy and the hand while the hand closes in?", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
