"""The Rerun telemetry sink: the only module of devlearn that imports rerun (rerun-sdk 0.41).

Entity layout (docs/recording.md has the full table; the default blueprint shows every part):

- ``camera/{left,right}``: the eye's pinhole (a frustum in 3-D), its ``image`` (JPEG) and the
  detections found in that very image, ``ball`` (and ``track`` for a tracking caller).
- ``robot/...``: the URDF; ``robot/joint_transforms/<joint>`` poses it (wheels included);
  ``world/chassis`` places it by the robot's own dead reckoning; ``world/floor``.
- ``estimate/toy``: where the learner believes a toy is (the grasp point of R1's arm pose).
- ``sim/truth/toys``: the simulator's true toy positions (hidden in the blueprint).
- ``lcas/<stage>/G``, ``networks/<net>/...``: learning curves, one point per epoch.
- ``samples/<pool>``, ``visual_space/<pool>``, ``joints/<group>/<joint>``, ``perception/toy_hue_deg``,
  ``events``, ``grasp/*``.

Timelines: ``epoch`` (global, increasing across stages; every curve and event carries it),
``sim_time`` (the robot clock, seconds), ``try`` (one per sample try and evaluation trial).
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlparse

import cv2
import numpy as np

# The SDK's native core logs its own errors to stderr (several lines per failed gRPC write); the
# sink reports each failure in one line instead. RUST_LOG set by the user still wins.
os.environ.setdefault("RUST_LOG", "off")
import rerun as rr  # noqa: E402 - after the log filter, which the native core reads when loaded
import rerun.blueprint as rrb  # noqa: E402
from rerun.urdf import UrdfTree  # noqa: E402

from devlearn.recording.telemetry import Level, Sink  # noqa: E402
from robot_hal import StereoFrame  # noqa: E402

Mode = Literal["save", "spawn", "connect", "serve"]
MODES = ("save", "spawn", "connect", "serve")
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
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
# HAL wheel names -> URDF wheel joints (m1 front left, m2 front right).
WHEEL_JOINTS = {"m1": "front_left_wheel_joint", "m2": "front_right_wheel_joint"}


class RerunSinkError(RuntimeError):
    """The Rerun sink could not be opened (no display for the viewer, a bad path, ...)."""


def default_blueprint(show_truth: bool = False) -> rrb.Blueprint:
    """Cameras on the left; the 3-D world, learning curves and logs on the right; opens on ``epoch``.
    The simulator's truth is hidden unless ``show_truth`` (one click shows it in the viewer)."""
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
                    rrb.TimeSeriesView(origin="networks", name="network error"),
                    rrb.TimeSeriesView(origin="lcas", name="LCAS G(i)"),
                ),
                rrb.Tabs(
                    rrb.TextLogView(origin="events", name="events"),
                    rrb.TextLogView(origin="grasp", name="grasps"),
                    rrb.TimeSeriesView(origin="samples", name="samples"),
                    rrb.TimeSeriesView(origin="joints", name="joints"),
                    rrb.Spatial3DView(origin="visual_space", name="visual space"),
                ),
                row_shares=[3, 2, 2],
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline="epoch", expanded=False),
        collapse_panels=True,
    )


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _reachable(host: str, port: int, timeout: float) -> str | None:
    """None if something accepts TCP connections at host:port, else why not."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except OSError as exc:
        return exc.strerror or str(exc)


def _warn(text: str) -> None:
    print(f"devlearn: warning: {text}", file=sys.stderr, flush=True)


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
        warn: Callable[[str], None] = _warn,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"rerun sink: mode must be save, spawn, connect or serve, got {mode!r}")
        if image_every < 1:
            raise ValueError(f"rerun sink: image_every must be >= 1, got {image_every}")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise ValueError(f"rerun sink: jpeg_quality must be in 1..100, got {jpeg_quality}")
        if mode == "save" and path is None:
            raise ValueError("rerun sink: mode 'save' needs a path for the .rrd file")
        self.mode = mode
        self.image_every = int(image_every)
        self.jpeg_quality = jpeg_quality
        self.flush_timeout = float(flush_timeout)
        self.warn = warn
        self.joint_map = {**WHEEL_JOINTS, **(joint_map or {})}
        self.unknown_joints: set[str] = set()
        self.path = Path(path) if path is not None else None
        self.url: str | None = None  # where a viewer connects (serve) or what we stream to (connect, spawn)
        self.viewer: subprocess.Popen | None = None  # the viewer process of spawn mode
        self._urdf: UrdfTree | None = None
        self._closed = False
        self._stereo_count = 0
        self._sim_s = 0.0
        self._epoch: int | None = None
        self._try = 0
        self._resolution: dict[str, tuple[int, int]] = {}
        self._last: dict[str, float | np.ndarray] = {}
        self._camera = None  # StereoCameraModel, from describe_robot
        self._oracle = None
        self._wheel = (0.04, 0.2)  # radius, track (m)
        self._odometry: dict[str, float] | None = None
        self._pose = np.zeros(3)  # x, y, yaw from dead reckoning
        bp = blueprint if blueprint is not None else default_blueprint()
        # Chunks of a few seconds: each chunk carries its own schema, so the batcher's default of
        # milliseconds made a recording mostly overhead (9 MB instead of 1.3 MB for the tiny run).
        self.rec = rr.RecordingStream(app_id, batcher_config=rr.ChunkBatcherConfig(
            flush_tick=BATCH_SECONDS, flush_num_bytes=4 << 20, flush_num_rows=100_000))
        self.rec.set_log_time_enabled(False)  # the wall clock of each record: sim_time says more, for less
        sinks: list[Any] = []
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise RerunSinkError(f"rerun: cannot write {self.path}: {exc.strerror or exc}") from None
            sinks.append(rr.FileSink(str(self.path)))
        if mode == "serve":
            host, port = bind or ("127.0.0.1", DEFAULT_PORT)
            if _reachable(host, port, 0.2) is None:
                raise RerunSinkError(f"rerun serve: {host}:{port} is already in use; pick another with "
                                     "--rerun-bind HOST:PORT")
            sinks.append(rr.GrpcServerSink(bind_ip=host, port=port))
            shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
            self.url = f"rerun+http://{shown}:{port}/proxy"
        elif mode == "spawn":
            if not _has_display():
                raise RerunSinkError(
                    "rerun spawn: no display to open the viewer on (DISPLAY/WAYLAND_DISPLAY unset); "
                    "use --rerun serve and connect a viewer from another machine, or --rerun save")
            port = (bind or ("127.0.0.1", DEFAULT_PORT))[1]
            self.url = f"rerun+http://127.0.0.1:{port}/proxy"
            if _reachable("127.0.0.1", port, 0.2) is not None:  # no viewer there yet: start one on loopback
                self.viewer = subprocess.Popen(
                    [sys.executable, "-m", "rerun", "--bind", "127.0.0.1", "--port", str(port),
                     "--expect-data-soon"],
                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                    start_new_session=True)
                deadline = time.monotonic() + max(connect_timeout, 10.0)
                while (_reachable("127.0.0.1", port, 0.2) is not None and time.monotonic() < deadline
                       and self.viewer.poll() is None):  # a viewer that could not start does not listen
                    time.sleep(0.1)
            self._add_grpc(sinks, self.url, connect_timeout)
        elif mode == "connect":
            self.url = url or DEFAULT_URL
            self._add_grpc(sinks, self.url, connect_timeout)
        if not sinks:
            raise RerunSinkError(f"rerun {mode}: nothing to record to (no file, and the viewer is unreachable)")
        try:
            self.rec.set_sinks(*sinks, default_blueprint=bp)
        except Exception as exc:  # the SDK raises plain RuntimeErrors from its native core
            raise RerunSinkError(f"rerun {mode} failed: {exc}; try --rerun save") from exc
        for eye in ("left", "right"):  # how detections look, once: an outline, so the toy stays visible
            self.rec.log(f"camera/{eye}/ball", rr.Boxes2D.from_fields(colors=[255, 230, 0], radii=0.6, draw_order=20.0),
                         static=True)

    def _add_grpc(self, sinks: list, url: str, timeout: float) -> None:
        parsed = urlparse(url)
        if parsed.scheme not in ("rerun", "rerun+http", "rerun+https") or not parsed.hostname:
            raise RerunSinkError(f"rerun connect {url}: expected rerun+http://HOST:PORT/proxy")
        port = parsed.port or (443 if parsed.scheme == "rerun+https" else DEFAULT_PORT)
        why = _reachable(parsed.hostname, port, timeout)
        if why is not None:
            self.warn(f"rerun viewer at {url} unreachable ({why}); recording to the file only")
            return
        sinks.append(rr.GrpcSink(url))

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

    # ----- the robot and its world --------------------------------------------------------------
    def describe_robot(self, robot: Any) -> None:
        """What the 3-D scene needs from the robot, once: the URDF, the cameras, the wheels, the floor,
        and in simulation the oracle (toy truth, read again with every stereo frame)."""
        if getattr(robot, "urdf", None) is not None:
            self.log_robot_model(robot.urdf)
        desc = getattr(robot, "description", None)
        if desc is not None:
            self._wheel = (float(desc.wheel_radius), float(desc.track))
        self._camera = robot.head.camera_model
        self._oracle = robot.oracle
        if self._oracle is not None:  # the oracle's base frame is on the floor
            self.rec.log("sim/truth/toys", rr.Points3D.from_fields(radii=0.02, colors=[60, 200, 60]),
                         rr.CoordinateFrame(FOOTPRINT), static=True)
        self.rec.log("world/floor", rr.Boxes3D(half_sizes=[[1.0, 1.0, 0.002]], centers=[[0.5, 0, -0.002]],
                                               colors=[[200, 196, 184]], fill_mode="solid"), static=True)
        # The URDF root is the wheel axle, a wheel radius above the robot's footprint on the floor.
        self.rec.log("world/chassis/axle", rr.Transform3D(translation=[0, 0, self._wheel[0]],
                                                          parent_frame=FOOTPRINT, child_frame="base_link"), static=True)
        self._log_chassis()
        half = self._camera.baseline / 2
        for eye, side in (("left", 1.0), ("right", -1.0)):
            # Hangs camera/<eye> on the tilt link, so the frustum and its image follow the head.
            self.rec.log(f"camera/{eye}/mount", rr.Transform3D(
                translation=[LENS_FORWARD, side * half, 0.0], mat3x3=OPTICAL_IN_LINK,
                parent_frame=CAMERA_LINK, child_frame=f"tf#/camera/{eye}"), static=True)

    def _log_chassis(self) -> None:
        if not self._changed("world/chassis", self._pose):
            return
        x, y, yaw = self._pose
        self.rec.log("world/chassis", rr.Transform3D(
            translation=[x, y, 0.0], rotation=rr.RotationAxisAngle(axis=[0, 0, 1], radians=yaw),
            parent_frame="tf#/world", child_frame=FOOTPRINT))

    def log_chassis_reset(self) -> None:
        self._pose = np.zeros(3)
        self._log_chassis()

    def log_odometry(self, positions: Mapping[str, float]) -> None:
        """Wheel angles (rad, HAL names): the wheels turn in 3-D and the chassis moves by dead reckoning."""
        left, right = (float(positions[n]) for n in WHEEL_JOINTS)
        if self._odometry is not None:
            radius, track = self._wheel
            dl = (left - self._odometry["m1"]) * radius
            dr = (right - self._odometry["m2"]) * radius
            heading = self._pose[2] + (dr - dl) / (2 * track)
            self._pose += [(dl + dr) / 2 * math.cos(heading), (dl + dr) / 2 * math.sin(heading), (dr - dl) / track]
        self._odometry = {"m1": left, "m2": right}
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
            self.rec.log(f"camera/{eye}/image", self._image(img))
            items = dets if isinstance(dets, (list, tuple)) else [dets]
            balls = [d for d in items if d is not None]
            self.rec.log(f"camera/{eye}/ball", rr.Boxes2D.from_fields(
                centers=[[d.u, d.v] for d in balls], half_sizes=[[d.radius, d.radius] for d in balls]))
        self._log_truth()
        self.rec.set_time("sim_time", duration=self._sim_s)

    def log_track(self, frame: StereoFrame, points: Sequence[tuple[float, float]], sigma_px: float) -> None:
        """The filter's estimate on each eye's image, as a circle of one standard deviation (at least
        a pixel); logged with every look the filter took, whether its image was kept or not."""
        self.rec.set_time("sim_time", duration=float(frame.stamp_left))
        for eye, (u, v) in zip(("left", "right"), points, strict=True):
            self.rec.log(f"camera/{eye}/track", rr.Points2D([[u, v]], radii=max(1.0, sigma_px),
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

    def _log_pinhole(self, eye: str, width: int, height: int) -> None:
        if self._resolution.get(eye) == (width, height):
            return
        self._resolution[eye] = (width, height)
        if self._camera is None:
            self.rec.log(f"camera/{eye}", rr.Pinhole(focal_length=float(width), width=width, height=height,
                                                     image_plane_distance=0.08))
            return
        cam = getattr(self._camera, eye).scaled(width, height)
        self.rec.log(f"camera/{eye}", rr.Pinhole(
            image_from_camera=[[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]], width=width, height=height,
            camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.08))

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
        try:
            self.rec.flush(timeout_sec=self.flush_timeout)
        except Exception as exc:
            self.warn(f"rerun: the live stream failed at the final flush (limit {self.flush_timeout:g} s): "
                      f"{_one_line(exc)}; the file is complete, the viewer may miss the last records")
        try:
            self.rec.disconnect()
        except Exception as exc:
            self.warn(f"rerun: disconnect failed ({_one_line(exc)})")
        if self.path is not None and self.path.is_file():
            self._compact()

    def _compact(self) -> None:
        """Merge the file's many small chunks (a few seconds each) into few: 3-4x smaller, and a
        viewer loads it faster. Kept as written if Rerun's optimizer fails or takes too long."""
        tmp = self.path.with_name(self.path.name + ".compact")
        try:
            subprocess.run([sys.executable, "-m", "rerun", "rrd", "optimize", str(self.path), "-o", str(tmp)],
                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           check=True, timeout=max(60.0, self.flush_timeout))
            os.replace(tmp, self.path)
        except (OSError, subprocess.SubprocessError) as exc:
            tmp.unlink(missing_ok=True)
            self.warn(f"rerun: could not compact {self.path} ({_one_line(exc)}); it is kept as written")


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


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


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
