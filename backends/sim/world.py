"""The PyBullet world of one simulated robot: its own physics client, the floor, the robot body,
the toys, and the planar base frame everything public is expressed in.

Base frame (the HAL's "robot base frame"): origin on the floor below the midpoint of the driven front
axle, x forward, y left, z up. It follows the chassis in x, y and yaw only, so heights stay heights
above the floor even if the chassis rocks a little.
"""

from __future__ import annotations

import colorsys
import math
import os
import sys

import numpy as np

from backends.sim._pybullet import p
from backends.sim.config import SimConfig
from robot_hal import HalConnectionError, RobotDescription

# Facts of robot.urdf that code needs.
WHEEL_JOINTS = {"m1": "front_left_wheel_joint", "m2": "front_right_wheel_joint"}
FINGER_JOINTS = ("left_finger_joint", "right_finger_joint")
# Joints whose child links make up the arm (the turret, upper arm, hand and fingers).
ARM_LINKS = ("shoulder", "elbow", "wrist", *FINGER_JOINTS)
HAND_LINK = "wrist"  # the hand is the child link of the wrist joint
TILT_LINK = "tilt"  # cameras sit on the child link of the tilt joint
# Point between the finger pads, in the hand frame (m): where a held ball's centre is.
GRASP_POINT = (0.17, 0.0, 0.0)
# Optical centres sit this far ahead of the tilt axis, on the tilt link's x axis (m).
LENS_FORWARD = 0.02


# Seeded toy hues keep at least this far (degrees) from the robot's own saturated colours: the
# arm's blue (224 deg), the fingers' red (0 deg) and the hand marker's cyan (180 deg), which a toy
# of the same hue would merge with; the distractor (the opposite hue) then keeps clear of them too.
TOY_HUE_GAP = 35.0
BODY_HUES = (0.0, 180.0, 224.0)
HAND_GREY = (0.85, 0.85, 0.88, 1)  # the hand's own colour (build_urdf.MATERIALS)


def body_hue_gap(deg: float) -> float:
    """Degrees around the hue circle from ``deg`` to the nearest of the robot's own hues."""
    return min(min(abs(deg - b) % 360, 360 - abs(deg - b) % 360) for b in BODY_HUES)


def toy_colors(config: SimConfig, seed: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The toys' colour and the distractor's (the opposite hue), RGB 0..1. Seeded: a hue of the seed's
    own, drawn from a generator of its own (the caretaker's placements stay the same)."""
    h, s, v = colorsys.rgb_to_hsv(*config.toy_color)
    if config.toy_color_seeded:
        rng = np.random.default_rng([seed, 3])
        while True:
            deg = float(rng.uniform(0.0, 360.0))
            if body_hue_gap(deg) >= TOY_HUE_GAP:
                break
        h = deg / 360.0
    return colorsys.hsv_to_rgb(h, s, v), colorsys.hsv_to_rgb((h + 0.5) % 1.0, s, v)


class World:
    """Owns one physics client. Built by ``connect()``, released by ``close()``; never shared."""

    def __init__(self, description: RobotDescription, config: SimConfig, seed: int = 0, gui: bool = False):
        self.description = description
        self.config = config
        self.gui = gui
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.client: int | None = None
        self.robot = -1
        self.joint: dict[str, int] = {}
        self.toys: list[int] = []
        self.distractors: list[int] = []
        self.toy_color, self.distractor_color = toy_colors(config, seed)
        self.steps = 0  # never reset: simulated time stays monotonic across reconnects
        self._toy_shapes: tuple[int, int] | None = None
        # The floor's shaded colour once the cameras paint it themselves (see cameras.FloorPainter).
        self.floor_shade: np.ndarray | None = None
        self.floor_half = (10.0, 10.0, 0.05)
        self._inertial = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        # The last motor command of each joint (PyBullet keeps it inside the body, where a snapshot
        # cannot read it back): URDF name -> (target position or None, target velocity, force, max velocity).
        self._motors: dict[str, tuple[float | None, float, float, float]] = {}

    # -- lifecycle --------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.client is not None

    def connect(self) -> None:
        mode = "GUI" if self.gui else "DIRECT"
        if self.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's GUI exits the whole process when it finds no X server; refuse first.
            raise HalConnectionError("sim: gui=True needs a display (DISPLAY is not set); use gui=False")
        try:
            client = p.connect(p.GUI if self.gui else p.DIRECT)
        except p.error as e:
            raise HalConnectionError(f"sim: cannot start a PyBullet {mode} server ({e})") from e
        if client < 0:
            raise HalConnectionError(f"sim: cannot start a PyBullet {mode} server")
        self.client = client
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self.client is None:
            return
        try:
            p.disconnect(physicsClientId=self.client)
        except p.error:
            pass  # the server is already gone (e.g. the GUI window was closed)
        self.client = None
        self.toys, self.distractors = [], []

    def _build(self) -> None:
        cfg, cid = self.config, self.client
        p.resetSimulation(physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=cfg.timestep, numSolverIterations=cfg.solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        p.setGravity(0, 0, -cfg.gravity, physicsClientId=cid)
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        # Floor: a static 20 m square slab whose top face is z = 0.
        half = self.floor_half
        self.floor_shade = None
        floor_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        floor_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(*cfg.floor_color, 1),
                                        physicsClientId=cid)
        self.floor = p.createMultiBody(0, floor_col, floor_vis, basePosition=(0, 0, -half[2]),
                                       physicsClientId=cid)
        p.changeDynamics(self.floor, -1, lateralFriction=cfg.floor_friction, physicsClientId=cid)
        try:
            flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
            self.robot = p.loadURDF(str(cfg.urdf_path), basePosition=(0, 0, self.description.wheel_radius),
                                    flags=flags, physicsClientId=cid)
        except p.error as e:
            raise HalConnectionError(f"sim: cannot load the robot model {cfg.urdf_path} ({e})") from e
        self.joint = {p.getJointInfo(self.robot, j, physicsClientId=cid)[1].decode(): j
                      for j in range(p.getNumJoints(self.robot, physicsClientId=cid))}
        info = p.getDynamicsInfo(self.robot, -1, physicsClientId=cid)
        self._inertial = (info[3], info[4])
        self._apply_limits()
        self._apply_friction()
        self._couple_fingers()
        self._filter_self_collisions()
        self._dress_marker()
        self.toys, self.distractors = [], []
        self._toy_shapes = None
        self._motors = {}
        self.set_base_pose(*cfg.start_pose)

    def _apply_limits(self) -> None:
        """Make the HAL limits hard stops in the physics too, so nothing drifts past them."""
        cid = self.client
        for spec in (*self.description.head.values(), *self.description.arm.values()):
            if spec.name == "gripper":
                continue
            p.changeDynamics(self.robot, self.joint[spec.name], jointLowerLimit=spec.lower,
                             jointUpperLimit=spec.upper, physicsClientId=cid)
        for name in FINGER_JOINTS:
            p.changeDynamics(self.robot, self.joint[name], jointLowerLimit=0.0,
                             jointUpperLimit=self.config.finger_travel, physicsClientId=cid)

    def _apply_friction(self) -> None:
        cfg, cid = self.config, self.client
        pairs = ((WHEEL_JOINTS.values(), cfg.wheel_friction), (FINGER_JOINTS, cfg.finger_friction))
        for names, friction in pairs:
            for name in names:
                p.changeDynamics(self.robot, self.joint[name], lateralFriction=friction, physicsClientId=cid)
        for name in FINGER_JOINTS:
            # A friction anchor stops a pinched ball from creeping along the pads.
            p.changeDynamics(self.robot, self.joint[name], frictionAnchor=1,
                             contactStiffness=cfg.finger_contact_stiffness,
                             contactDamping=cfg.finger_contact_damping, physicsClientId=cid)

    def _dress_marker(self) -> None:
        """Paint the hand marker (the hand link's sphere) the description's colour; for a robot
        described without one, the hand's grey, which no colour detector finds (TinyRenderer draws a
        transparent shape opaque). Its size and place are the model's: a description that moves it
        is refused."""
        marker, cid, hand = self.description.marker, self.client, self.joint[HAND_LINK]
        shapes = [s for s in p.getVisualShapeData(self.robot, physicsClientId=cid) if s[1] == hand]
        index, shape = next((k, s) for k, s in enumerate(shapes) if s[2] == p.GEOM_SPHERE)
        if marker is None:
            p.changeVisualShape(self.robot, hand, shapeIndex=index, rgbaColor=HAND_GREY, physicsClientId=cid)
            return
        radius, place = shape[3][0], np.array(shape[5])  # in the hand's frame
        if abs(radius - marker.radius) > 1e-6 or np.abs(place - marker.position).max() > 1e-6:
            raise HalConnectionError(f"sim: robot.marker radius {marker.radius} at {list(marker.position)} is not "
                                     f"the model's ({radius:g} at {[round(float(v), 6) for v in place]}); change "
                                     f"config/body.toml and run python -m backends.sim.build_urdf")
        p.changeVisualShape(self.robot, hand, shapeIndex=index, rgbaColor=(*marker.color, 1), physicsClientId=cid)

    def marker_point(self) -> np.ndarray | None:
        """World centre of the hand marker (evaluation and benchmarks only), None without one."""
        if self.description.marker is None:
            return None
        pos, rot = self.link_frame(HAND_LINK)
        return pos + rot @ np.array(self.description.marker.position)

    def _filter_self_collisions(self) -> None:
        """Arm links cannot reach each other inside the joint limits; skipping those pairs saves the
        narrow phase every step. The arm still collides with the chassis, wheels, mast and head."""
        arm = [self.joint[n] for n in ARM_LINKS]
        for i, a in enumerate(arm):
            for b in arm[i + 1:]:
                p.setCollisionFilterPair(self.robot, self.robot, a, b, 0, physicsClientId=self.client)

    def _couple_fingers(self) -> None:
        """Gear the fingers together (a real gripper's linkage): without it both push at full force
        and a held ball drifts sideways between them."""
        left, right = (self.joint[n] for n in FINGER_JOINTS)
        gear = p.createConstraint(self.robot, left, self.robot, right, p.JOINT_GEAR, (0, 1, 0), (0, 0, 0),
                                  (0, 0, 0), physicsClientId=self.client)
        p.changeConstraint(gear, gearRatio=-1, maxForce=5 * self.config.gripper_force, erp=0.8,
                           physicsClientId=self.client)

    # -- time -------------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        try:
            for _ in range(n):
                p.stepSimulation(physicsClientId=self.client)
        except p.error as e:  # e.g. the GUI window was closed
            raise HalConnectionError(f"sim: the physics server stopped answering ({e})") from e
        self.steps += n

    @property
    def time(self) -> float:
        return self.steps * self.config.timestep

    # -- joints -----------------------------------------------------------------------------------
    def joint_states(self, names: tuple[str, ...]) -> list[tuple[float, float]]:
        """(position, velocity) of each joint, URDF names."""
        states = p.getJointStates(self.robot, [self.joint[n] for n in names], physicsClientId=self.client)
        return [(s[0], s[1]) for s in states]

    def servo(self, name: str, target: float, force: float, max_velocity: float) -> None:
        self._motors[name] = (target, 0.0, force, max_velocity)
        p.setJointMotorControl2(self.robot, self.joint[name], p.POSITION_CONTROL, targetPosition=target,
                                force=force, maxVelocity=max_velocity, positionGain=self.config.servo_gain,
                                physicsClientId=self.client)

    def spin(self, name: str, velocity: float, force: float) -> None:
        self._motors[name] = (None, velocity, force, 0.0)
        p.setJointMotorControl2(self.robot, self.joint[name], p.VELOCITY_CONTROL, targetVelocity=velocity,
                                force=force, physicsClientId=self.client)

    def limp(self, names: tuple[str, ...]) -> None:
        """Torque off: no motor force at all (PyBullet's default motors would otherwise hold)."""
        for name in names:
            self.spin(name, 0.0, 0.0)

    def reset_joint(self, name: str, position: float) -> None:
        p.resetJointState(self.robot, self.joint[name], position, 0.0, physicsClientId=self.client)

    # -- the whole state, for a checkpoint ------------------------------------------------------------
    def snapshot(self) -> dict:
        """Everything that moves, JSON-able: the chassis' and every joint's position and velocity, every
        toy's pose and velocity, the distractors' places and each joint's last motor command. With the
        scene rebuilt, :meth:`restore` makes the same physics go on (contact caches aside, which a
        rebuild clears in every process alike)."""
        cid = self.client
        pos, orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(self.robot, physicsClientId=cid)
        movable = [n for n, j in self.joint.items()
                   if p.getJointInfo(self.robot, j, physicsClientId=cid)[2] != p.JOINT_FIXED]
        joints = {n: list(s) for n, s in zip(movable, self.joint_states(tuple(movable)), strict=True)}
        toys = []
        for body in self.toys:
            tpos, torn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            tlin, tang = p.getBaseVelocity(body, physicsClientId=cid)
            toys.append([list(tpos), list(torn), list(tlin), list(tang)])
        distractors = [list(p.getBasePositionAndOrientation(b, physicsClientId=cid)[0]) for b in self.distractors]
        return {"base": [list(pos), list(orn), list(lin), list(ang)], "joints": joints, "toys": toys,
                "distractors": distractors, "motors": {n: list(m) for n, m in self._motors.items()}}

    def restore(self, snap: dict) -> None:
        """Rebuild the scene and put it in the state :meth:`snapshot` saved."""
        cid = self.client
        self._build()
        pos, orn, lin, ang = snap["base"]
        p.resetBasePositionAndOrientation(self.robot, pos, orn, physicsClientId=cid)
        p.resetBaseVelocity(self.robot, lin, ang, physicsClientId=cid)
        for name, (q, qd) in snap["joints"].items():
            p.resetJointState(self.robot, self.joint[name], q, qd, physicsClientId=cid)
        for tpos, torn, tlin, tang in snap["toys"]:
            body = self.add_toy(np.array(tpos))
            p.resetBasePositionAndOrientation(body, tpos, torn, physicsClientId=cid)
            p.resetBaseVelocity(body, tlin, tang, physicsClientId=cid)
        for dpos in snap["distractors"]:
            self.add_distractor(np.array(dpos))
        for name, (target, velocity, force, max_velocity) in snap["motors"].items():
            if target is None:
                self.spin(name, velocity, force)
            else:
                self.servo(name, target, force, max_velocity)

    # -- frames -----------------------------------------------------------------------------------
    def base_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the base frame in the world."""
        com_pos, com_orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        inv_pos, inv_orn = p.invertTransform(*self._inertial)
        pos, orn = p.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
        m = p.getMatrixFromQuaternion(orn)
        return pos[0], pos[1], math.atan2(m[3], m[0])

    def set_base_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport the chassis (at rest, wheels on the floor) to a world pose."""
        orn = p.getQuaternionFromEuler((0, 0, yaw))
        pos, com_orn = p.multiplyTransforms((x, y, self.description.wheel_radius), orn, *self._inertial)
        p.resetBasePositionAndOrientation(self.robot, pos, com_orn, physicsClientId=self.client)
        p.resetBaseVelocity(self.robot, (0, 0, 0), (0, 0, 0), physicsClientId=self.client)

    def _base_transform(self) -> tuple[np.ndarray, np.ndarray]:
        x, y, yaw = self.base_pose()
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, 0.0])

    def to_base(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) into the base frame."""
        rot, origin = self._base_transform()
        return (np.asarray(points, dtype=float) - origin) @ rot

    def to_world(self, points: np.ndarray) -> np.ndarray:
        rot, origin = self._base_transform()
        return np.asarray(points, dtype=float) @ rot.T + origin

    def link_frame(self, joint_name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and 3x3 rotation of the child link of ``joint_name`` (URDF link frame)."""
        state = p.getLinkState(self.robot, self.joint[joint_name], computeForwardKinematics=1,
                               physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rot

    def grasp_point(self) -> np.ndarray:
        """World point between the finger pads."""
        pos, rot = self.link_frame(HAND_LINK)
        return pos + rot @ np.array(GRASP_POINT)

    def camera_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World 4x4 poses of the left and right optical frames (OpenCV: x right, y down, z forward)."""
        pos, rot = self.link_frame(TILT_LINK)
        # Columns: camera x = -link y, camera y = -link z, camera z = link x.
        cam_rot = np.column_stack((-rot[:, 1], -rot[:, 2], rot[:, 0]))
        half = self.description.camera.baseline / 2
        poses = []
        for side in (+1.0, -1.0):  # left lens on +y of the link, right on -y
            pose = np.eye(4)
            pose[:3, :3] = cam_rot
            pose[:3, 3] = pos + rot @ np.array([LENS_FORWARD, side * half, 0.0])
            poses.append(pose)
        return poses[0], poses[1]

    # -- toys -------------------------------------------------------------------------------------
    def add_toy(self, world_position: np.ndarray) -> int:
        cfg, cid = self.config, self.client
        if self._toy_shapes is None:
            col = p.createCollisionShape(p.GEOM_SPHERE, radius=cfg.toy_radius, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=cfg.toy_radius, rgbaColor=(*self.toy_color, 1),
                                      specularColor=(0, 0, 0), physicsClientId=cid)
            self._toy_shapes = (col, vis)
        body = p.createMultiBody(cfg.toy_mass, *self._toy_shapes, basePosition=tuple(world_position),
                                 physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=cfg.toy_friction, rollingFriction=cfg.toy_rolling_friction,
                         spinningFriction=cfg.toy_rolling_friction, frictionAnchor=1, physicsClientId=cid)
        self.toys.append(body)
        return body

    def remove_toy(self, body: int) -> None:
        p.removeBody(body, physicsClientId=self.client)
        self.toys.remove(body)

    def add_distractor(self, world_position: np.ndarray) -> int:
        """A ball of another colour that the cameras see and nothing touches (no collision shape)."""
        cid = self.client
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=self.config.toy_radius,
                                  rgbaColor=(*self.distractor_color, 1), specularColor=(0, 0, 0), physicsClientId=cid)
        body = p.createMultiBody(0, -1, vis, basePosition=tuple(world_position), physicsClientId=cid)
        self.distractors.append(body)
        return body

    def remove_toys(self) -> None:
        """Every toy and distractor away."""
        for body in self.toys + self.distractors:
            p.removeBody(body, physicsClientId=self.client)
        self.toys, self.distractors = [], []

    def toy_world_positions(self) -> np.ndarray:
        out = np.empty((len(self.toys), 3))
        for i, body in enumerate(self.toys):
            out[i] = p.getBasePositionAndOrientation(body, physicsClientId=self.client)[0]
        return out

    def finger_contacts(self) -> tuple[dict[int, float], dict[int, float]]:
        """Per finger (left, right): toy body -> summed normal force (N) of its contacts with that toy."""
        toys = set(self.toys)
        out = []
        for name in FINGER_JOINTS:
            forces: dict[int, float] = {}
            contacts = p.getContactPoints(bodyA=self.robot, linkIndexA=self.joint[name],
                                          physicsClientId=self.client)
            for c in contacts:
                if c[2] in toys:
                    forces[c[2]] = forces.get(c[2], 0.0) + c[9]
            out.append(forces)
        return out[0], out[1]

    def touches_robot(self, body: int, margin: float) -> bool:
        return bool(p.getClosestPoints(body, self.robot, margin, physicsClientId=self.client))

    def hold_in_place(self, body: int) -> int:
        """Pin a toy to where it is (the caretaker's hand) until ``release``; returns the constraint."""
        pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return p.createConstraint(body, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0), (0, 0, 0), pos,
                                  physicsClientId=self.client)

    def release(self, constraint: int) -> None:
        p.removeConstraint(constraint, physicsClientId=self.client)
