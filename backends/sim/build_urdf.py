"""Writes robot.urdf, the simulated robot, from primitives (boxes, cylinders, spheres, capsules) with
inertias computed from their masses. The URDF file is what ships; edit the geometry here and run
``python -m backends.sim.build_urdf`` (``--check`` fails when the shipped file is out of date).

Frames: base_link's origin is the midpoint of the driven front axle, x forward, y left, z up; the
axle is one wheel radius (``wheel_radius`` of config/body.toml) above the floor. tests/sim/ik.py
restates the arm's lengths.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from devlearn_config import shipped

from robot_hal.configfile import read_robot_toml

URDF_PATH = Path(__file__).resolve().parent / "robot.urdf"

# The wheels as the robot description has them (config/body.toml), the one place they are written.
_BODY = read_robot_toml(shipped("body.toml"))["robot"]
WHEEL_RADIUS, TRACK = float(_BODY["wheel_radius"]), float(_BODY["track"])
# The hand marker: a visual-only ball, the hand link's last visual shape, so the physics is the same
# with or without it (World paints it the hand's grey for a robot described without one, and checks
# its size and place against the description at connect).
MARKER = _BODY["marker"]
HALF_PI = math.pi / 2
MATERIALS = {"chassis": (0.25, 0.27, 0.3, 1), "wheel": (0.08, 0.08, 0.08, 1), "arm": (0.2, 0.35, 0.75, 1),
             "hand": (0.85, 0.85, 0.88, 1), "finger": (0.75, 0.15, 0.15, 1), "head": (0.3, 0.3, 0.32, 1),
             "lens": (0.05, 0.05, 0.05, 1),
             "marker": (*MARKER["color"], 1)}


def box_inertia(m: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    return m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12


def cylinder_inertia(m: float, r: float, h: float, axis: str = "z") -> tuple[float, float, float]:
    across, along = m * (3 * r * r + h * h) / 12, m * r * r / 2
    return {"z": (across, across, along), "y": (across, along, across), "x": (along, across, across)}[axis]


def sphere_inertia(m: float, r: float) -> tuple[float, float, float]:
    v = 2 * m * r * r / 5
    return v, v, v


def _nums(values) -> str:
    return " ".join(f"{x:.6g}" for x in values)


def _geometry(kind: str, dims: tuple[float, ...]) -> str:
    if kind == "box":
        return f'<box size="{_nums(dims)}"/>'
    if kind == "sph":
        return f'<sphere radius="{dims[0]:.6g}"/>'
    tag = {"cyl": "cylinder", "cap": "capsule"}[kind]
    return f'<{tag} radius="{dims[0]:.6g}" length="{dims[1]:.6g}"/>'


def link(name, mass, inertia, com, shapes, friction=None) -> str:
    """shapes: (kind, dims, xyz, rpy, material, collides)."""
    out = [f'  <link name="{name}">']
    if friction is not None:
        out.append(f'    <contact><lateral_friction value="{friction}"/><rolling_friction value="0"/>'
                   f'<spinning_friction value="0"/></contact>')
    out.append(f'    <inertial><origin xyz="{_nums(com)}"/><mass value="{mass}"/>'
               f'<inertia ixx="{inertia[0]:.6g}" iyy="{inertia[1]:.6g}" izz="{inertia[2]:.6g}" '
               f'ixy="0" ixz="0" iyz="0"/></inertial>')
    for kind, dims, xyz, rpy, material, collides in shapes:
        origin = f'<origin xyz="{_nums(xyz)}" rpy="{_nums(rpy)}"/>'
        out.append(f'    <visual>{origin}<geometry>{_geometry(kind, dims)}</geometry>'
                   f'<material name="{material}"/></visual>')
        if collides:
            out.append(f'    <collision>{origin}<geometry>{_geometry(kind, dims)}</geometry></collision>')
    out.append('  </link>')
    return "\n".join(out)


def joint(name, kind, parent, child, xyz, axis=None, limit=None, damping=0.0) -> str:
    """limit: (lower, upper, effort, velocity)."""
    s = [f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
         f'<origin xyz="{_nums(xyz)}" rpy="0 0 0"/>']
    if axis:
        s.append(f'<axis xyz="{_nums(axis)}"/>')
    if limit:
        s.append(f'<limit lower="{limit[0]}" upper="{limit[1]}" effort="{limit[2]}" velocity="{limit[3]}"/>')
    if damping:
        s.append(f'<dynamics damping="{damping}" friction="0"/>')
    s.append('</joint>')
    return "".join(s)


def chassis() -> list[str]:
    # 0.30 x 0.16 x 0.06 box from x = -0.24 to 0.06, its bottom 1 cm below the axle; driven front
    # wheels; frictionless caster spheres at the rear so the base can turn on the spot.
    parts = [link("base_link", 2.0, box_inertia(2.0, 0.30, 0.16, 0.06), (-0.09, 0, 0.02),
                  [("box", (0.30, 0.16, 0.06), (-0.09, 0, 0.02), (0, 0, 0), "chassis", True)])]
    for side, y in (("left", TRACK / 2), ("right", -TRACK / 2)):
        tyre = ("cyl", (WHEEL_RADIUS, 0.03), (0, 0, 0), (HALF_PI, 0, 0), "wheel", True)
        parts.append(link(f"front_{side}_wheel", 0.15, cylinder_inertia(0.15, WHEEL_RADIUS, 0.03, "y"),
                          (0, 0, 0), [tyre], friction=1.0))
        parts.append(joint(f"front_{side}_wheel_joint", "continuous", "base_link", f"front_{side}_wheel",
                           (0, y, 0), axis=(0, 1, 0), limit=(0, 0, 5, 30)))
    for side, y in (("left", 0.05), ("right", -0.05)):
        parts.append(link(f"rear_{side}_caster", 0.05, sphere_inertia(0.05, 0.02), (0, 0, 0),
                          [("sph", (0.02,), (0, 0, 0), (0, 0, 0), "wheel", True)], friction=0.0))
        parts.append(joint(f"rear_{side}_caster_joint", "fixed", "base_link", f"rear_{side}_caster",
                           (-0.2, y, -0.02)))
    return parts


def arm() -> list[str]:
    # Yaw turret on the chassis top above the front axle; elbow axis 0.16 m above the floor; upper
    # arm 0.20 m; hand from the wrist to the grasp point 0.17 m. Mechanical stops here are wider than
    # the HAL limits in config/sim.toml (which the backend also applies to the physics).
    parts = [link("shoulder_link", 0.15, cylinder_inertia(0.15, 0.025, 0.07), (0, 0, 0.035),
                  [("cyl", (0.025, 0.07), (0, 0, 0.035), (0, 0, 0), "arm", True)]),
             joint("shoulder", "revolute", "base_link", "shoulder_link", (0, 0, 0.05), axis=(0, 0, 1),
                   limit=(-1.6, 1.6, 10, 5), damping=0.05),
             link("upper_arm", 0.12, box_inertia(0.12, 0.2, 0.03, 0.03), (0.1, 0, 0),
                  [("box", (0.2, 0.03, 0.03), (0.1, 0, 0), (0, 0, 0), "arm", True)]),
             joint("elbow", "revolute", "shoulder_link", "upper_arm", (0, 0, 0.07), axis=(0, 1, 0),
                   limit=(-1.6, 1.0, 10, 5), damping=0.05),
             link("hand", 0.06, box_inertia(0.06, 0.125, 0.05, 0.02), (0.08, 0, 0),
                  [("box", (0.125, 0.025, 0.02), (0.0725, 0, 0), (0, 0, 0), "hand", True),
                   ("box", (0.01, 0.11, 0.02), (0.13, 0, 0), (0, 0, 0), "hand", True),
                   ("sph", (float(MARKER["radius"]),), tuple(MARKER["position"]), (0, 0, 0), "marker", False)]),
             joint("wrist", "revolute", "upper_arm", "hand", (0.2, 0, 0), axis=(0, 1, 0),
                   limit=(-1.0, 2.5, 10, 5), damping=0.02)]
    # Fingers: a backing plate carrying a square ring of four capsule rails (half side A, radius RC)
    # around the grasp point; a ball nests in the two rings, held by their shape and not by friction
    # alone (flat pads let it creep out within a few hundred moves).
    a, rc, gx = 0.012, 0.004, 0.17
    for side, sgn in (("left", 1), ("right", -1)):
        rails = [("cap", (rc, 2 * a), (gx + dx, sgn * rc, 0), (0, 0, 0), "finger", True) for dx in (-a, a)]
        rails += [("cap", (rc, 2 * a), (gx, sgn * rc, dz), (0, HALF_PI, 0), "finger", True) for dz in (-a, a)]
        plate = ("box", (0.051, 0.004, 2 * (a + rc)), (0.1605, sgn * (2 * rc + 0.002), 0), (0, 0, 0),
                 "finger", True)
        parts.append(link(f"{side}_finger", 0.02, box_inertia(0.02, 0.051, 0.01, 0.032),
                          (0.1605, sgn * 0.006, 0), [plate, *rails], friction=2.0))
        parts.append(joint(f"{side}_finger_joint", "prismatic", "hand", f"{side}_finger", (0, 0, 0),
                           axis=(0, sgn, 0), limit=(0, 0.04, 20, 1)))
    return parts


def head() -> list[str]:
    # Mast at the rear; pan about z, tilt about -y (positive tilt looks up); the lenses are visual
    # only (the backend renders from the config's baseline).
    return [link("mast", 0.1, box_inertia(0.1, 0.02, 0.02, 0.34), (0, 0, 0.17),
                 [("box", (0.02, 0.02, 0.34), (0, 0, 0.17), (0, 0, 0), "head", True)]),
            joint("mast_joint", "fixed", "base_link", "mast", (-0.2, 0, 0.05)),
            link("pan_link", 0.04, box_inertia(0.04, 0.03, 0.03, 0.03), (0, 0, 0.015),
                 [("box", (0.03, 0.03, 0.03), (0, 0, 0.015), (0, 0, 0), "head", True)]),
            joint("pan", "revolute", "mast", "pan_link", (0, 0, 0.34), axis=(0, 0, 1),
                  limit=(-1.6, 1.6, 5, 5), damping=0.02),
            link("tilt_link", 0.06, box_inertia(0.06, 0.03, 0.1, 0.025), (0, 0, 0),
                 [("box", (0.03, 0.1, 0.025), (0, 0, 0), (0, 0, 0), "head", True),
                  ("cyl", (0.008, 0.01), (0.02, 0.03, 0), (0, HALF_PI, 0), "lens", False),
                  ("cyl", (0.008, 0.01), (0.02, -0.03, 0), (0, HALF_PI, 0), "lens", False)]),
            joint("tilt", "revolute", "pan_link", "tilt_link", (0, 0, 0.045), axis=(0, -1, 0),
                  limit=(-1.6, 1.0, 5, 5), damping=0.02)]


def urdf_text() -> str:
    parts = ['<?xml version="1.0"?>',
             '<!-- devlearn simulated robot, primitives only; generated by backends/sim/build_urdf.py.',
             '     Frame of base_link: origin at the midpoint of the driven front axle, x forward, y left,',
             '     z up; the axle is 0.04 m (wheel radius) above the floor. Joint limits here are mechanical',
             '     stops; the HAL limits in config/sim.toml are tighter and are applied at connect. -->',
             '<robot name="devlearn_sim">']
    parts += [f'  <material name="{n}"><color rgba="{_nums(c)}"/></material>' for n, c in MATERIALS.items()]
    parts += [*chassis(), *arm(), *head(), '</robot>']
    return "\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="write backends/sim/robot.urdf")
    parser.add_argument("--check", action="store_true", help="only report whether robot.urdf is up to date")
    args = parser.parse_args(argv)
    text = urdf_text()
    if args.check:
        current = URDF_PATH.read_text() if URDF_PATH.exists() else ""
        print(f"{URDF_PATH}: {'up to date' if current == text else 'out of date'}")
        return 0 if current == text else 1
    URDF_PATH.write_text(text)
    print(f"wrote {URDF_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
