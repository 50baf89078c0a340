"""A printed chessboard in the simulated world, for `devlearn calibrate stereo --capture --backend sim`.

Sim-only and explicit: the calibration capture builds one ``CalibrationBoard`` on a connected
SimRobot and moves it between shots, as a person holding the board would. The learner never sees it.

The board is made of boxes, not a texture: a white plate (the paper with its margin) and one thin
black box per dark square just in front of it. TinyRenderer draws flat-coloured boxes with exact
edges, while texture sampling would blur and alias the squares. The bodies have no collision
shape and no mass, so they never touch the robot or the physics.
"""

from __future__ import annotations

import numpy as np

from backends.sim._pybullet import p
from backends.sim.robot import SimRobot
from robot_hal import LifecycleError

WHITE = (0.92, 0.92, 0.92, 1.0)
BLACK = (0.08, 0.08, 0.08, 1.0)
# Plate thickness and how far the dark squares stand proud of it (m): enough to win the depth test.
PLATE_THICKNESS = 0.002
SQUARE_LIFT = 0.0005


class CalibrationBoard:
    """``cols`` x ``rows`` inner corners, squares ``square`` metres wide, ``margin`` squares of white
    paper around the outer squares (the detector needs a light border).

    Board frame, as OpenCV's object points: origin at the first inner corner, x along the columns,
    y along the rows, z into the board (the printed face looks along -z).
    """

    def __init__(self, robot: SimRobot, cols: int, rows: int, square: float, margin: float = 0.5):
        if not robot.world.connected:
            raise LifecycleError("calibration board: the sim robot is not connected (call connect() first)")
        self.world = robot.world
        self.cols, self.rows, self.square, self.margin = cols, rows, square, margin
        cid = self.world.client
        s = square
        # Paper: squares span one square beyond the outer inner corners, plus the margin.
        x0, x1 = -s * (1 + margin), (cols - 1 + 1 + margin) * s
        y0, y1 = -s * (1 + margin), (rows - 1 + 1 + margin) * s
        half = ((x1 - x0) / 2, (y1 - y0) / 2, PLATE_THICKNESS / 2)
        plate = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=WHITE, specularColor=(0, 0, 0),
                                    visualFramePosition=((x0 + x1) / 2, (y0 + y1) / 2, PLATE_THICKNESS / 2),
                                    physicsClientId=cid)
        self.plate = p.createMultiBody(0, -1, plate, physicsClientId=cid)
        centres = [((qx + 0.5) * s, (qy + 0.5) * s, -SQUARE_LIFT / 2)
                   for qy in range(-1, rows) for qx in range(-1, cols) if (qx + qy) % 2 == 0]
        # One link per dark square: TinyRenderer drops shapes beyond the first few of a visual shape array.
        dark = p.createVisualShape(p.GEOM_BOX, halfExtents=(s / 2, s / 2, SQUARE_LIFT / 2), rgbaColor=BLACK,
                                   specularColor=(0, 0, 0), physicsClientId=cid)
        count = len(centres)
        self.squares = p.createMultiBody(0, -1, -1, linkMasses=[0.0] * count,
                                         linkCollisionShapeIndices=[-1] * count,
                                         linkVisualShapeIndices=[dark] * count, linkPositions=centres,
                                         linkOrientations=[(0, 0, 0, 1)] * count,
                                         linkInertialFramePositions=[(0, 0, 0)] * count,
                                         linkInertialFrameOrientations=[(0, 0, 0, 1)] * count,
                                         linkParentIndices=[0] * count, linkJointTypes=[p.JOINT_FIXED] * count,
                                         linkJointAxis=[(0, 0, 1)] * count, physicsClientId=cid)
        self.hide()

    def place(self, pose: np.ndarray) -> None:
        """Put the board at a 4x4 world pose of its frame."""
        pos = pose[:3, 3].tolist()
        orn = _quaternion(pose[:3, :3])
        for body in (self.plate, self.squares):
            p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.world.client)

    def place_in_view(self, pose_in_left_camera: np.ndarray) -> None:
        """Put the board at a pose given in the left camera's optical frame (x right, y down, z forward)."""
        left, _ = self.world.camera_poses()
        self.place(left @ pose_in_left_camera)

    def hide(self) -> None:
        """Out of sight: far below the floor."""
        pose = np.eye(4)
        pose[2, 3] = -50.0
        self.place(pose)

    def remove(self) -> None:
        if self.world.connected:
            for body in (self.plate, self.squares):
                p.removeBody(body, physicsClientId=self.world.client)


def _quaternion(rot: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method, stable for every rotation)."""
    m = np.asarray(rot, dtype=float)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q = tuple(q)
    return tuple(float(v) for v in q)
