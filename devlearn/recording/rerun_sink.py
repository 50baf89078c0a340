"""The Rerun telemetry sink: records into Rerun entities (rerun-sdk 0.41). Where they go (file, viewer,
server) is ``rerun_link``'s; these two are the only modules of devlearn that import rerun.

Entity layout (docs/recording.md has the full table; the default blueprint shows every part):

- ``camera/{left,right}``: the eye's pinhole (a frustum in 3-D) at its native resolution, hung on
  its optical frame (``mount``, on the tilt link), its ``image`` (JPEG, always at native size) and
  the detections found in that very image, ``ball`` (and ``track`` for a tracking caller).
- ``tries``: one record per try (game, constraint, outcome, sample), what ``devlearn export`` reads.
- ``robot/...``: the URDF; ``robot/joint_transforms/<joint>`` poses it (wheels included);
  ``world/chassis`` places it by the robot's own dead reckoning; ``world/floor``.
- ``estimate/toy``: where the learner believes a toy is (the grasp point of R1's arm pose).
- ``sim/truth/toys``: the simulator's true toy positions (hidden in the blueprint).
- ``lcas/<stage>/G``, ``networks/<net>/...``: learning curves, one point per epoch.
- ``samples/<pool>``, ``visual_space/<pool>``, ``joints/<group>/<joint>``, ``perception/toy_hue_deg``,
  ``events``, ``grasp/*``.
- ``fleet/robot_<k>/{tries,<game>}`` (``--robots N``): each body's tries as a log and the samples
  (or toys held) they gave, on the ``try`` timeline.

Timelines: ``epoch`` (global, increasing across stages; every curve and event carries it),
``sim_time`` (the robot clock, seconds), ``try`` (one per sample try and evaluation trial).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

# The SDK's native core logs its own errors to stderr (several lines per failed gRPC write); the
# sink reports each failure in one line instead. RUST_LOG set by the user still wins.
os.environ.setdefault("RUST_LOG", "off")
import rerun as rr  # noqa: E402 - after the log filter, which the native core reads when loaded
import rerun.blueprint as rrb  # noqa: E402
from rerun.urdf import UrdfTree  # noqa: E402

from devlearn.recording.dead_reckoning import DeadReckoning  # noqa: E402
from devlearn.recording.rerun_link import (  # noqa: E402
    Mode,
    RerunLink,
    RerunSinkError,
    warn_on_stderr,
)
from devlearn.recording.telemetry import Level, Sink  # noqa: E402
from robot_hal import StereoFrame  # noqa: E402

# JPEG quality of the stored images. Standard (not optimised) Huffman tables on purpose: they are the
# same in every image, so the file's own compression removes them; optimised ones made it 15 % bigger.
DEFAULT_JPEG_QUALITY = 55
BATCH_SECONDS = 2.0  # how long records wait to be batched into a chunk (a live viewer's latency)
# Paths whose records are learning curves: one point per epoch, on the epoch timeline.
CURVE_PREFIXES = ("lcas/", "networks/")
# The camera optical frame (x right, y down, z forward) in the tilt link (x forward, y left, z up),
# columns = the optical axes; the lenses sit LENS_FORWARD ahead of the link origin (robot.urdf).
OPTICAL_IN_LINK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
LENS_FORWARD = 0.02
CAMERA_LINK = "tilt_link"
FOOTPRINT = "base_footprint"  # the chassis pose on the floor (the oracle's base frame)
# Between the finger pads, in the hand link (the child of the wrist joint).
GRASP_POINT = (0.17, 0.0, 0.0)
HAND_JOINT = "wrist"
TRIES = "tries"  # one record per try: game, constraint, outcome, sample (docs/export.md)
# HAL wheel names -> URDF wheel joints (m1 front left, m2 front right).
WHEEL_JOINTS = {"m1": "front_left_wheel_joint", "m2": "front_right_wheel_joint"}


# Where a plot's legend covers no curve: errors and G fall, the last stage's lowest, so the top right
# stays empty; pool sizes rise from zero, leaving the top left. (The default corner, bottom right, is
# where falling curves end.)
FALLING_LEGEND = rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop)
RISING_LEGEND = rrb.PlotLegend(corner=rrb.components.Corner2D.LeftTop)


def default_blueprint(show_truth: bool = False, robots: int = 1) -> rrb.Blueprint:
    """Cameras on the left; the 3-D world, learning curves and logs on the right; opens on ``epoch``.
    The simulator's truth is hidden unless ``show_truth`` (one click shows it in the viewer). A fleet
    (``robots`` > 1) adds each robot's tries and samples."""
    fleet = [rrb.TimeSeriesView(origin="fleet", name="fleet: samples per robot", plot_legend=RISING_LEGEND),
             rrb.TextLogView(origin="fleet", name="fleet: tries per robot")] if robots > 1 else []
    world = rrb.Spatial3DView(
        origin="/", name="world",
        contents=["world/**", "robot/**", "- robot/**/collision_geometries/**", "camera/**", "estimate/**",
                  "sim/truth/**"],
        overrides={"sim/truth": rrb.EntityBehavior(visible=show_truth)},
        # From behind the robot's left shoulder, the start pose and the reach region in view.
        eye_controls=rrb.EyeControls3D(position=[-0.45, 0.55, 0.55], look_target=[0.25, 0.0, 0.1],
                                       eye_up=[0, 0, 1]))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera/left", name="left eye"),
                rrb.Spatial2DView(origin="camera/right", name="right eye"),
            ),
            rrb.Vertical(
                world,
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="networks", name="network error", plot_legend=FALLING_LEGEND),
                    rrb.TimeSeriesView(origin="lcas", name="LCAS G(i)", plot_legend=FALLING_LEGEND),
                ),
                rrb.Tabs(
                    rrb.TextLogView(origin="events", name="events"),
                    rrb.TextLogView(origin="grasp", name="grasps"),
                    rrb.TimeSeriesView(origin="samples", name="samples", plot_legend=RISING_LEGEND),
                    rrb.TimeSeriesView(origin="joints", name="joints"),
                    rrb.Spatial3DView(origin="visual_space", name="visual space"),
                    *fleet,
                ),
                row_shares=[3, 2, 2],
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline="epoch", expanded=False),
        collapse_panels=True,
    )


class RerunSink(Sink):
    """Telemetry into a Rerun recording.

    Modes: ``save`` writes ``path`` (.rrd); ``serve`` also serves the recording over gRPC on ``bind``
    (``(host, port)``, default 127.0.0.1:9876) for a viewer to connect to; ``connect`` also streams
    to the viewer at ``url``; ``spawn`` starts a viewer bound to 127.0.0.1 and streams to it. Every mode
    but ``spawn`` without a path writes the file. A viewer that cannot be reached, or stops answering,
    costs one warning line: the file goes on being written. Connects and the final flush are bounded
    by ``connect_timeout`` and ``flush_timeout`` seconds.

    ``joint_map`` renames HAL joint names to URDF joint names for :meth:`log_robot_pose` (joints the
    URDF lacks are ignored and counted in ``unknown_joints``). Images are stored JPEG-compressed at
    ``jpeg_quality`` (None: raw); ``image_every`` keeps one stereo pair in n, with its detections.
    """

    def __init__(
        self,
        mode: Mode,
        path: str | os.PathLike | None = None,
        url: str | None = None,
        bind: tuple[str, int] | None = None,
        app_id: str = "devlearn",
        joint_map: Mapping[str, str] | None = None,
        blueprint: rrb.Blueprint | None = None,
        image_every: int = 1,
        jpeg_quality: int | None = DEFAULT_JPEG_QUALITY,
        connect_timeout: float = 2.0,
        flush_timeout: float = 10.0,
        warn: Callable[[str], None] = warn_on_stderr,
    ) -> None:
        self.link = RerunLink(mode, path, url, bind, connect_timeout, flush_timeout, warn)  # checks the mode
        if image_every < 1:
            raise ValueError(f"rerun sink: image_every must be >= 1, got {image_every}")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise ValueError(f"rerun sink: jpeg_quality must be in 1..100, got {jpeg_quality}")
        self.image_every = int(image_every)
        self.jpeg_quality = jpeg_quality
        self.warn = warn
        self.joint_map = {**WHEEL_JOINTS, **(joint_map or {})}
        self.unknown_joints: set[str] = set()
        self._urdf: UrdfTree | None = None
        self._closed = False
        self._stereo_count = 0
        self._sim_s = 0.0
        self._epoch: int | None = None
        self._try = 0
        self._fleet: dict[tuple[int, str], list[int]] = {}  # (robot, game) -> [tries, samples or successes]
        self._resolution: dict[str, tuple[int, int]] = {}  # each eye's native (width, height)
        self._last: dict[str, float | np.ndarray] = {}
        self._camera = None  # StereoCameraModel, from describe_robot
        self._oracle = None
        self._chassis: DeadReckoning | None = None  # from describe_robot, when the robot has wheels described
        bp = blueprint if blueprint is not None else default_blueprint()
        # Chunks of a few seconds: each chunk carries its own schema, so the batcher's default of
        # milliseconds made a recording mostly overhead (9 MB instead of 1.3 MB for the tiny run).
        self.rec = rr.RecordingStream(app_id, batcher_config=rr.ChunkBatcherConfig(
            flush_tick=BATCH_SECONDS, flush_num_bytes=4 << 20, flush_num_rows=100_000))
        self.rec.set_log_time_enabled(False)  # the wall clock of each record: sim_time says more, for less
        self.link.open(self.rec, bp)
        for eye in ("left", "right"):  # how detections look, once: an outline, so the toy stays visible
            self.rec.log(f"camera/{eye}/ball", rr.Boxes2D.from_fields(colors=[255, 230, 0], radii=0.6, draw_order=20.0),
                         static=True)

    @property
    def mode(self) -> str:
        return self.link.mode

    @property
    def url(self) -> str | None:
        """Where a viewer connects (serve) or what the recording streams to (connect, spawn)."""
        return self.link.url

    @property
    def viewer(self) -> subprocess.Popen | None:
        """The viewer process spawn mode started, if it had to."""
        return self.link.viewer

    # ----- timelines ----------------------------------------------------------------------------
    def set_time(self, sim_s: float, step: int) -> None:  # noqa: ARG002 - step is the caller's counter
        self._sim_s = float(sim_s)
        self.rec.set_time("sim_time", duration=self._sim_s)

    def set_epoch(self, epoch: int) -> None:
        self._epoch = int(epoch)
        self.rec.set_time("epoch", sequence=self._epoch)
        self.rec.disable_timeline("try")  # a try belongs to the collection it was part of

    def begin_try(self) -> None:
        self._try += 1
        self.rec.set_time("try", sequence=self._try)

    def end_try(self, game: str, constraint: str, outcome: str, sample: dict[str, Any] | None = None,
                robot: int | None = None) -> None:
        """The try's record on ``tries``, at its last time: what the export reads an episode's fields
        from. The sample as JSON, exact (floats as Python writes them back). A fleet's try also names
        its robot, and goes on that robot's timeline (``fleet/robot_K``: its tries as a log, the
        samples or successes they gave as a count)."""
        self.rec.log(TRIES, rr.AnyValues(game=game, constraint=constraint, outcome=outcome,
                                         sample=json.dumps(_plain(sample or {})),
                                         **({"robot": robot} if robot is not None else {})))
        if robot is None:
            return
        got = outcome in ("sample", "success")
        counts = self._fleet.setdefault((robot, game), [0, 0])
        counts[0] += 1
        counts[1] += got
        self.rec.log(f"fleet/robot_{robot}/tries", rr.TextLog(
            f"robot {robot}, {game} try {counts[0]}: {outcome}", level="INFO" if got else "DEBUG"))
        self.rec.log(f"fleet/robot_{robot}/{game}", rr.Scalars(float(counts[1])))

    # ----- the robot and its world --------------------------------------------------------------
    def describe_robot(self, robot: Any) -> None:
        """What the 3-D scene needs from the robot, once: the URDF, the cameras, the wheels, the floor,
        and in simulation the oracle (toy truth, read again with every stereo frame)."""
        if getattr(robot, "urdf", None) is not None:
            self.log_robot_model(robot.urdf)
        desc = getattr(robot, "description", None)
        if desc is not None:
            self._chassis = DeadReckoning(desc.wheel_radius, desc.track)
        self._camera = robot.head.camera_model
        self._oracle = robot.oracle
        if self._oracle is not None:  # the oracle's base frame is on the floor
            self.rec.log("sim/truth/toys", rr.Points3D.from_fields(radii=0.02, colors=[60, 200, 60]),
                         rr.CoordinateFrame(FOOTPRINT), static=True)
        self.rec.log("world/floor", rr.Boxes3D(half_sizes=[[1.0, 1.0, 0.002]], centers=[[0.5, 0, -0.002]],
                                               colors=[[200, 196, 184]], fill_mode="solid"), static=True)
        # The URDF root is the wheel axle, a wheel radius above the robot's footprint on the floor.
        self.rec.log("world/chassis/axle", rr.Transform3D(translation=[0, 0, desc.wheel_radius if desc else 0.0],
                                                          parent_frame=FOOTPRINT, child_frame="base_link"), static=True)
        self._log_chassis()
        half = self._camera.baseline / 2
        for eye, side in (("left", 1.0), ("right", -1.0)):
            # The eye's optical frame on the tilt link, so the frustum and its image follow the head;
            # the pinhole hangs camera/<eye> (the image plane) on it: each frame has one parent.
            self.rec.log(f"camera/{eye}/mount", rr.Transform3D(
                translation=[LENS_FORWARD, side * half, 0.0], mat3x3=OPTICAL_IN_LINK,
                parent_frame=CAMERA_LINK, child_frame=optical_frame(eye)), static=True)
            model = getattr(self._camera, eye)
            self._log_pinhole(eye, model.width, model.height)

    def _log_chassis(self) -> None:
        pose = self._chassis.pose if self._chassis is not None else np.zeros(3)
        if not self._changed("world/chassis", pose):
            return
        x, y, yaw = pose
        self.rec.log("world/chassis", rr.Transform3D(
            translation=[x, y, 0.0], rotation=rr.RotationAxisAngle(axis=[0, 0, 1], radians=yaw),
            parent_frame="tf#/world", child_frame=FOOTPRINT))

    def log_chassis_reset(self) -> None:
        if self._chassis is not None:
            self._chassis.reset()
        self._log_chassis()

    def log_odometry(self, positions: Mapping[str, float]) -> None:
        """Wheel angles (rad, HAL names): the wheels turn in 3-D and the chassis moves by dead reckoning."""
        left, right = (float(positions[n]) for n in WHEEL_JOINTS)
        if self._chassis is not None:
            self._chassis.update({"m1": left, "m2": right})
        self._log_chassis()
        self.log_robot_pose({"m1": left, "m2": right})

    # ----- records ------------------------------------------------------------------------------
    def log_stereo(self, frame: StereoFrame, detections: Sequence[Any] = ()) -> None:
        """Both images at their capture time, each with the detections found in it and the head pose
        read with it; ``detections`` is ``(left, right)``, each a Detection, None or a list of them."""
        keep = self._stereo_count % self.image_every == 0
        self._stereo_count += 1
        if not keep:
            return
        self.rec.set_time("sim_time", duration=float(frame.stamp_left))
        self.log_joints("head", frame.head)
        self.log_robot_pose(frame.head)
        pairs = list(detections) + [None] * (2 - len(detections))
        for eye, img, dets in (("left", frame.left, pairs[0]), ("right", frame.right, pairs[1])):
            self._log_pinhole(eye, img.shape[1], img.shape[0])
            sx, sy = self._scale(eye, img)
            if (sx, sy) != (1.0, 1.0):  # pixels shown as the blocks they were: nearest neighbour
                img = cv2.resize(img, self._resolution[eye], interpolation=cv2.INTER_NEAREST)
            self.rec.log(f"camera/{eye}/image", self._image(img))
            items = dets if isinstance(dets, (list, tuple)) else [dets]
            balls = [d for d in items if d is not None]
            self.rec.log(f"camera/{eye}/ball", rr.Boxes2D.from_fields(
                centers=[[d.u * sx, d.v * sy] for d in balls],
                half_sizes=[[d.radius * sx, d.radius * sy] for d in balls]))
        self._log_truth()
        self.rec.set_time("sim_time", duration=self._sim_s)

    def log_track(self, frame: StereoFrame, points: Sequence[tuple[float, float]], sigma_px: float) -> None:
        """The filter's estimate on each eye's image, as a circle of one standard deviation (at least
        a pixel); logged with every look the filter took, whether its image was kept or not."""
        self.rec.set_time("sim_time", duration=float(frame.stamp_left))
        for eye, img, (u, v) in zip(("left", "right"), (frame.left, frame.right), points, strict=True):
            self._log_pinhole(eye, img.shape[1], img.shape[0])
            sx, sy = self._scale(eye, img)
            self.rec.log(f"camera/{eye}/track", rr.Points2D([[u * sx, v * sy]], radii=max(1.0, sigma_px) * sx,
                                                            colors=[0, 220, 255]))
        self.rec.set_time("sim_time", duration=self._sim_s)

    def _image(self, rgb: np.ndarray) -> Any:
        if self.jpeg_quality is None:
            return rr.Image(rgb, color_model="RGB")
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            return rr.Image(rgb, color_model="RGB")
        return rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg")

    def _changed(self, key: str, value: Any, tol: float = 1e-6) -> bool:
        """Whether ``value`` differs from the last one logged under ``key`` (and remembers it): an
        unchanged pose or reading is not logged again, the viewer shows the latest either way."""
        last = self._last.get(key)
        # Joint readings, most calls, as floats: np.allclose took 3.4 s of a profiled quick run's 22 s
        # of telemetry.
        if isinstance(value, int | float | np.number):
            value = float(value)
            changed = not isinstance(last, float) or not abs(value - last) <= tol
            if changed:
                self._last[key] = value
            return changed
        value = np.array(value, dtype=float)  # a copy: the caller may update its array in place
        if (isinstance(last, np.ndarray) and last.shape == value.shape
                and (value.size == 0 or float(np.abs(last - value).max()) <= tol)):
            return False
        self._last[key] = value
        return True

    def _scale(self, eye: str, img: np.ndarray) -> tuple[float, float]:
        """From this image's pixels to the eye's native ones (a lowered resolution shows enlarged)."""
        width, height = self._resolution[eye]
        return width / img.shape[1], height / img.shape[0]

    def _log_pinhole(self, eye: str, width: int, height: int) -> None:
        """The eye's pinhole, once, at its native resolution (the camera model's, else the first
        image's): every image is shown at that size, so the stream never changes its dimensions."""
        if eye in self._resolution:
            return
        self._resolution[eye] = (width, height)
        frames = {"parent_frame": optical_frame(eye), "child_frame": f"tf#/camera/{eye}"}
        if self._camera is None:
            self.rec.log(f"camera/{eye}", rr.Pinhole(focal_length=float(width), width=width, height=height,
                                                     image_plane_distance=0.08, **frames), static=True)
            return
        cam = getattr(self._camera, eye)
        self.rec.log(f"camera/{eye}", rr.Pinhole(
            image_from_camera=[[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]], width=width, height=height,
            camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.08, **frames), static=True)

    def _log_truth(self) -> None:
        if self._oracle is None:
            return
        toys = np.asarray(self._oracle.toy_positions(), dtype=np.float32).reshape(-1, 3)
        if not self._changed("sim/truth/toys", toys, 1e-4):
            return
        self.rec.log("sim/truth/toys", rr.Points3D.from_fields(positions=toys, labels=["truth"] * len(toys)))

    def log_joints(self, group: str, positions: dict[str, float]) -> None:
        for name, value in positions.items():
            if self._changed(f"joints/{group}/{name}", value):
                self.rec.log(f"joints/{group}/{name}", rr.Scalars(float(value)))

    def log_scalar(self, path: str, value: float) -> None:
        if self._epoch is not None and path.startswith(CURVE_PREFIXES):
            # Exactly one point per epoch, and only on the timelines a curve belongs to.
            self.rec.send_columns(path, indexes=[rr.TimeColumn("epoch", sequence=[self._epoch]),
                                                 rr.TimeColumn("sim_time", duration=[self._sim_s])],
                                  columns=rr.Scalars.columns(scalars=[float(value)]))
            return
        self.rec.log(path, rr.Scalars(float(value)))

    def log_event(self, text: str, level: Level = "INFO") -> None:
        self.rec.log("events", rr.TextLog(text, level=level))

    def log_points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        self.rec.log(path, rr.Points3D(pts, colors=colors, radii=0.01))

    def log_grasp(self, attempt: dict[str, Any]) -> None:
        success = attempt.get("success")
        text = ", ".join(f"{k}={_fmt(v)}" for k, v in attempt.items())
        self.rec.log("grasp/log", rr.TextLog(text, level="INFO" if success else "WARN"))
        if success is not None:
            self.rec.log("grasp/success", rr.Scalars(1.0 if success else 0.0))
        joints = attempt.get("joints")
        point = self.grasp_point(joints) if joints else None
        if point is not None:  # the learner's estimate of the toy: where R1's arm pose puts the hand
            self.rec.log("estimate/toy", rr.Points3D([point], radii=0.025, colors=[255, 160, 0], labels=["estimate"]),
                         rr.CoordinateFrame("base_link"))
        self._log_truth()

    def grasp_point(self, joints: Mapping[str, float]) -> np.ndarray | None:
        """The grasp point in the URDF root frame for arm joints ``joints`` (HAL names), or None
        without a URDF that has the hand."""
        if self._urdf is None:
            return None
        chain = []
        joint = self._urdf.get_joint_by_name(HAND_JOINT)
        while joint is not None:
            chain.append(joint)
            joint = next((j for j in self._urdf.joints() if j.child_link == joint.parent_link), None)
        if not chain:
            return None
        names = {self.joint_map.get(n, n): float(v) for n, v in joints.items()}
        pose = np.eye(4)
        for j in reversed(chain):
            pose = pose @ _joint_pose(j, names.get(j.name, 0.0))
        return (pose @ np.array([*GRASP_POINT, 1.0]))[:3]

    def log_robot_model(self, urdf_path: str | os.PathLike) -> None:
        """The URDF's geometry and fixed transforms (static) under ``robot``."""
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise FileNotFoundError(f"rerun sink: URDF {urdf_path} not found")
        try:
            self._urdf = UrdfTree.from_file_path(urdf_path, entity_path_prefix="robot")
            self._urdf.log_urdf_to_recording(self.rec)
        except Exception as exc:
            raise RerunSinkError(f"rerun sink: cannot load URDF {urdf_path}: {exc}") from exc

    def log_robot_pose(self, joints: dict[str, float]) -> None:
        """Poses the model: one Transform3D (named parent/child frames) per movable joint."""
        if self._urdf is None:
            return
        for name, value in joints.items():
            joint = self._urdf.get_joint_by_name(self.joint_map.get(name, name))
            if joint is None:
                self.unknown_joints.add(name)
                continue
            if joint.joint_type == "fixed" or not self._changed(f"pose/{joint.name}", value):
                continue
            tf = joint.compute_transform(float(value), clamp=False)  # the HAL already enforces limits
            # Whole (frames included): the URDF's static transforms already claim each joint's child frame.
            self.rec.log(f"robot/joint_transforms/{joint.name}", tf)

    def close(self) -> None:
        """Flush (bounded by ``flush_timeout``) and disconnect, which writes the .rrd footer. Idempotent,
        and never raises: a viewer that stopped answering is one warning line."""
        if self._closed:
            return
        self._closed = True
        self.link.close(self.rec)
def optical_frame(eye: str) -> str:
    """The named frame of an eye's optics (x right, y down, z forward), the mount's child."""
    return f"camera_{eye}_optical"


def _joint_pose(joint: Any, value: float) -> np.ndarray:
    """4x4 pose of a joint's child link in its parent link (URDF origin, then the motion)."""
    pose = np.eye(4)
    pose[:3, :3] = _rpy(*joint.origin_rpy)
    pose[:3, 3] = joint.origin_xyz
    motion = np.eye(4)
    axis = np.asarray(joint.axis, dtype=float)
    if joint.joint_type in ("revolute", "continuous"):
        motion[:3, :3] = _axis_angle(axis / np.linalg.norm(axis), value)
    elif joint.joint_type == "prismatic":
        motion[:3, 3] = axis * value
    return pose @ motion


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return (_axis_angle(np.array([0.0, 0, 1]), yaw) @ _axis_angle(np.array([0.0, 1, 0]), pitch)
            @ _axis_angle(np.array([1.0, 0, 0]), roll))


def _plain(v: Any) -> Any:
    """Numpy values of a try's sample as JSON's numbers and lists."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _fmt(v: Any) -> str:
    """Values of a grasp record, rounded for reading."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.3f}"
    if isinstance(v, np.ndarray):
        return np.array2string(v, precision=3)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items()) + "}"
    return str(v)
