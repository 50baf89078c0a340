"""Can the eyes see the toy while the hand closes in on it? The prerequisite of a visual servo of
hand to toy (issue 13, item 4), measured in the sim.

With a finished run's R1 (``--run``; without it, a quick-profile run is made first), the caretaker
puts a toy at ``--placements`` random spots of the reach region; the robot fixates it as a grasp
does, moves the open hand above R1's grasp pose, then down to it, and looks at each pose. Counts
how often the toy is found in both eyes, in one, in neither, and the same for the fingers (the one
part of the hand a servo could find by colour: the robot's own red, seen through a window around it;
the palm is grey like the floor). Writes docs/results/grasp-view.md.

    python benchmarks/bench_grasp_view.py [--run RUN] [--placements 20]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.results import publish, table  # noqa: E402
from devlearn import skills  # noqa: E402
from devlearn.commands.run import read_run_config, saved_robot_path  # noqa: E402
from devlearn.curriculum import Curriculum, RunSpec  # noqa: E402
from devlearn.telemetry import NullSink  # noqa: E402
from devlearn.vision import BallDetector, HsvWindow  # noqa: E402
from robot_hal import create_robot  # noqa: E402

POSES = ("above", "before closing")
# The fingers' red (robot.urdf "finger", hue 0) wraps around OpenCV's hue circle: two windows.
FINGERS = [BallDetector(colour=HsvWindow((0, 120, 50), (8, 255, 255))),
           BallDetector(colour=HsvWindow((172, 120, 50), (179, 255, 255)))]


def fingers_seen(image) -> bool:
    return any(d.detect(image) is not None for d in FINGERS)


def measure(run: Path, placements: int) -> tuple[dict[str, list[int]], dict[str, list[int]]]:
    saved, cfg = read_run_config(run, "--run")
    robot = create_robot(saved["backend"], saved_robot_path(saved, run, "--run"), seed=saved["seed"] + 77)
    curriculum = Curriculum(robot, cfg, RunSpec.from_saved(saved), run, NullSink(), saved["fingerprint"])
    curriculum.restore(world=False)
    learner, wait = curriculum.learner, cfg.timing.arm_move_s
    seen = {pose: [0, 0, 0] for pose in POSES}  # both eyes, one, none
    fingers = {pose: [0, 0, 0] for pose in POSES}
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
                fingers[pose][2 - fingers_seen(look.frame.left) - fingers_seen(look.frame.right)] += 1
            skills.park_arm(learner)
    return seen, fingers


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a finished run folder (default: make a quick-profile run, seed 0)")
    ap.add_argument("--placements", type=int, default=20)
    args = ap.parse_args(argv)
    run = args.run
    if run is None:
        run = Path(tempfile.mkdtemp(prefix="grasp-view-")) / "run"
        subprocess.run([sys.executable, "-m", "devlearn.cli", "--backend", "sim", "--profile", "quick", "--seed", "0",
                        "--rerun", "off", "--out", str(run)], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    seen, fingers = measure(run, args.placements)
    rows = [[pose, *seen[pose], *fingers[pose]] for pose in POSES]
    saved = read_run_config(run, "--run")[0]
    source = f"run `{args.run}`" if args.run else "a fresh run"
    body = (f"R1 of {source} ({saved['learner']['profile']} profile, seed {saved['seed']}), {args.placements} "
            f"placements in the reach region. The hand moves open to the pose above R1's grasp pose, then "
            f"down to it; the eyes look at each.\n\n"
            + table(["pose", "toy in both eyes", "in one eye", "in neither", "fingers in both eyes", "in one eye",
                     "in neither"], rows)
            + "\n\nThe upper arm runs from the shoulder below the head toward the toy, between the eyes "
              "and what the hand reaches for. The fingers are the one part of the hand a servo could find by "
              "colour; pointing down, the hand's grey body lies between them and the eyes.\n")
    print(body)
    publish("grasp-view", "Is the toy in view while the hand closes in?", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
