"""Rendering the head's two rectified cameras with PyBullet's TinyRenderer.

The OpenGL projection is built from the HAL's ideal pinhole (``CameraConfig.model()``): vertical
field of view, square pixels, principal point at the image centre, so what the learner computes
with the camera model is what the renderer drew.
"""

from __future__ import annotations

import math

import numpy as np

from backends.sim._pybullet import p
from backends.sim.world import World
from robot_hal import CameraModel, StereoCameraModel

# Fixed light, so images depend only on the scene (TinyRenderer has no shadows unless asked).
LIGHT_DIRECTION = (0.4, 0.3, 1.0)
# Half-pixel correction of TinyRenderer's raster convention, in pixels (u, v); see projection_matrix.
PIXEL_SHIFT = (0.5, 0.5)
# Depth-buffer value of a pixel where nothing was drawn (float32 just below 1).
EMPTY_DEPTH = np.nextafter(np.float32(1.0), np.float32(0.0))


def projection_matrix(model: CameraModel, near: float, far: float) -> tuple[float, ...]:
    """OpenGL projection equal to the pinhole ``model`` (which must be centred, with square pixels)."""
    if abs(model.fx - model.fy) > 1e-9 * model.fx or abs(model.cx - (model.width - 1) / 2) > 1e-9 \
            or abs(model.cy - (model.height - 1) / 2) > 1e-9:
        raise ValueError("sim cameras render only centred pinholes with square pixels")
    fov_deg = math.degrees(2 * math.atan((model.height / 2) / model.fy))
    matrix = list(p.computeProjectionMatrixFOV(fov_deg, model.width / model.height, near, far))
    # TinyRenderer puts the optical axis half a pixel right of and half a pixel above the image
    # centre (measured: blob centroids at u + 0.5, v - 0.5); shift NDC by one half pixel back.
    matrix[8] += PIXEL_SHIFT[0] * 2 / model.width
    matrix[9] += PIXEL_SHIFT[1] * 2 / model.height
    return tuple(matrix)


def view_matrix(pose: np.ndarray) -> tuple[float, ...]:
    """OpenGL view matrix of an optical frame pose (OpenCV axes: x right, y down, z forward)."""
    eye = pose[:3, 3]
    forward, down = pose[:3, 2], pose[:3, 1]
    return tuple(p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), (-down).tolist()))


def _render(world: World, width: int, height: int, view, projection) -> tuple[np.ndarray, np.ndarray]:
    """RGB image and depth buffer (``EMPTY_DEPTH`` or more where nothing was drawn)."""
    _, _, rgba, depth, _ = p.getCameraImage(width, height, view, projection, shadow=0,
                                            lightDirection=LIGHT_DIRECTION, renderer=p.ER_TINY_RENDERER,
                                            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=world.client)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    return np.ascontiguousarray(rgb), np.asarray(depth, dtype=np.float32).reshape(height, width)


class FloorPainter:
    """TinyRenderer spends most of a frame shading the floor (6.9 of 7.8 ms at 160x120, measured), so
    the floor is made invisible to the cameras and painted in afterwards: its colour under the fixed
    light is rendered once, and it goes into every empty pixel whose ray meets the floor slab's top
    within the far plane, which is where the renderer would have drawn it. Not in GUI mode, where the
    window shows the floor."""

    def __init__(self, world: World, model: CameraModel, near: float, far: float):
        self.world = world
        self.near, self.far = near, far
        u, v = np.meshgrid(np.arange(model.width), np.arange(model.height))
        # Each pixel's ray in the optical frame, scaled to unit depth along the optical axis.
        self.rays = np.stack([(u - model.cx) / model.fx, (v - model.cy) / model.fy, np.ones(u.shape)],
                             axis=-1).astype(np.float32)

    def ensure_hidden(self) -> None:
        """Render the floor's colour and hide it, once per built world."""
        world = self.world
        if world.gui or world.floor_shade is not None:
            return
        down = np.eye(4)
        down[:3, :3] = np.diag([1.0, -1.0, -1.0])  # optical z pointing at the floor
        down[:3, 3] = (-9.5, 9.5, 1.0)  # a corner of the floor, away from the robot and toys
        rgb, _ = _render(world, 8, 8, view_matrix(down), p.computeProjectionMatrixFOV(30.0, 1.0, 0.1, 2.0))
        world.floor_shade = rgb[4, 4].copy()
        p.changeVisualShape(world.floor, -1, rgbaColor=(0, 0, 0, 0), physicsClientId=world.client)

    def paint(self, rgb: np.ndarray, depth: np.ndarray, pose: np.ndarray) -> np.ndarray:
        world = self.world
        if world.floor_shade is None:
            return rgb
        eye = pose[:3, 3]
        dz = self.rays @ pose[2, :3].astype(np.float32)  # world z of each ray (per unit optical depth)
        # The ray meets z = 0 at optical depth s = -eye_z / dz; within (near, far) when dz < 0.
        floor = (depth >= EMPTY_DEPTH) & (dz * self.far < -eye[2]) & (dz * self.near > -eye[2])
        half = world.floor_half
        if max(abs(eye[0]) - half[0], abs(eye[1]) - half[1]) + self.far > 0:  # the view may pass the edge
            v, u = np.nonzero(floor)
            rays = self.rays[v, u] @ pose[:3, :3].T
            hit = eye[:2] - (eye[2] / rays[:, 2])[:, None] * rays[:, :2]
            off = (np.abs(hit[:, 0]) > half[0]) | (np.abs(hit[:, 1]) > half[1])
            floor[v[off], u[off]] = False
        np.copyto(rgb, world.floor_shade, where=floor[..., None])
        return rgb


class StereoRenderer:
    def __init__(self, world: World, model: StereoCameraModel, near: float, far: float):
        self.world = world
        self.model = model
        self.width, self.height = model.left.width, model.left.height
        self.projection = projection_matrix(model.left, near, far)
        self.floor = FloorPainter(world, model.left, near, far)

    def render_pose(self, pose: np.ndarray) -> np.ndarray:
        self.floor.ensure_hidden()
        rgb, depth = _render(self.world, self.width, self.height, view_matrix(pose), self.projection)
        return self.floor.paint(rgb, depth, pose)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        left, right = self.world.camera_poses()
        return self.render_pose(left), self.render_pose(right)
