"""The Rerun telemetry sink: the only module of devlearn that imports rerun (rerun-sdk 0.41).

Entity layout (the default blueprint shows these):
``camera/{left,right}/image`` and ``.../ball`` (detections as 2-D points with radii, tracks as
``.../track``), ``joints/<group>/<joint>`` scalars, any ``log_scalar`` path as given (e.g.
``train/R1/mae``, ``lcas/<stage>/G``), ``events`` text log, ``grasp/log`` text and
``grasp/success`` scalar, ``log_points`` paths as 3-D points, the robot model under ``robot``
with one joint transform per joint under ``robot/joint_transforms/<joint>``. Timelines:
``sim_time`` (seconds) and ``step``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.urdf import UrdfTree

from robot_hal import StereoFrame

from .telemetry import Level, Sink

Mode = Literal["save", "spawn", "connect"]
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"


class RerunSinkError(RuntimeError):
    """The Rerun sink could not be opened (no display for the viewer, no server to connect to, ...)."""


def default_blueprint() -> rrb.Blueprint:
    """Cameras on the left; robot, learning curves and events on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera/left", name="left eye"),
                rrb.Spatial2DView(origin="camera/right", name="right eye"),
            ),
            rrb.Vertical(
                rrb.Spatial3DView(origin="/", contents=["robot/**", "visual/**"], name="robot"),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="train", name="network error"),
                    rrb.TimeSeriesView(origin="lcas", name="LCAS G(i)"),
                ),
                rrb.Tabs(
                    rrb.TextLogView(origin="events", name="events"),
                    rrb.TimeSeriesView(origin="joints", name="joints"),
                    rrb.TextLogView(origin="grasp", name="grasps"),
                ),
                row_shares=[3, 2, 2],
            ),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class RerunSink(Sink):
    """Telemetry into a Rerun recording: saved to ``path`` (.rrd), a spawned viewer, or a running one.

    ``joint_map`` renames HAL joint names to URDF joint names for :meth:`log_robot_pose`
    (identity by default; joints the URDF lacks are ignored and counted in ``unknown_joints``).
    Images dominate a recording's size (160x120 RGB is 57 kB a frame per eye), so ``image_every``
    keeps one stereo pair in n (detections are logged every time) and ``jpeg_quality`` (1-100)
    stores them JPEG-compressed instead of raw.
    """

    def __init__(
        self,
        mode: Mode,
        path: str | os.PathLike | None = None,
        url: str | None = None,
        app_id: str = "devlearn",
        joint_map: Mapping[str, str] | None = None,
        blueprint: rrb.Blueprint | None = None,
        image_every: int = 1,
        jpeg_quality: int | None = None,
    ) -> None:
        if image_every < 1:
            raise ValueError(f"rerun sink: image_every must be >= 1, got {image_every}")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise ValueError(f"rerun sink: jpeg_quality must be in 1..100, got {jpeg_quality}")
        self.mode = mode
        self.image_every = int(image_every)
        self.jpeg_quality = jpeg_quality
        self._stereo_count = 0
        self.joint_map = dict(joint_map or {})
        self.unknown_joints: set[str] = set()
        self._urdf: UrdfTree | None = None
        self._closed = False
        bp = blueprint if blueprint is not None else default_blueprint()
        self.rec = rr.RecordingStream(app_id)
        try:
            if mode == "save":
                if path is None:
                    raise ValueError("rerun sink: mode 'save' needs a path for the .rrd file")
                self.path = Path(path)
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.rec.save(self.path, default_blueprint=bp)
            elif mode == "spawn":
                if not _has_display():
                    raise RerunSinkError(
                        "rerun spawn: no display to open the viewer on (DISPLAY/WAYLAND_DISPLAY unset); "
                        "use --rerun save to record to the run folder, or --rerun connect URL")
                self.rec.spawn(default_blueprint=bp)
            elif mode == "connect":
                self.rec.connect_grpc(url or DEFAULT_URL, default_blueprint=bp)
            else:
                raise ValueError(f"rerun sink: mode must be save, spawn or connect, got {mode!r}")
        except (RerunSinkError, ValueError):
            raise
        except Exception as exc:  # the SDK raises plain RuntimeErrors from its native core
            where = path if mode == "save" else (url or DEFAULT_URL) if mode == "connect" else "viewer"
            raise RerunSinkError(f"rerun {mode} ({where}) failed: {exc}; try --rerun save") from exc

    # ----- timeline -----------------------------------------------------------------------------
    def set_time(self, sim_s: float, step: int) -> None:
        self.rec.set_time("sim_time", duration=float(sim_s))
        self.rec.set_time("step", sequence=int(step))

    # ----- records ------------------------------------------------------------------------------
    def log_stereo(self, frame: StereoFrame, detections: Sequence[Any] = ()) -> None:
        """Both images; ``detections`` is ``(left, right)``, each a Detection/TrackState/None or a list."""
        pairs = list(detections) + [None] * (2 - len(detections))
        with_images = self._stereo_count % self.image_every == 0
        self._stereo_count += 1
        for eye, img, dets in (("left", frame.left, pairs[0]), ("right", frame.right, pairs[1])):
            if with_images:
                image = rr.Image(img, color_model="RGB")
                self.rec.log(f"camera/{eye}/image",
                             image if self.jpeg_quality is None else image.compress(self.jpeg_quality))
            items = dets if isinstance(dets, (list, tuple)) else [dets]
            balls = [d for d in items if d is not None and not hasattr(d, "status")]
            self.rec.log(f"camera/{eye}/ball", rr.Points2D(
                [[d.u, d.v] for d in balls], radii=[float(d.radius) for d in balls], colors=[255, 40, 40]))
            states = [d for d in items if d is not None and hasattr(d, "status")]
            if states:  # only a tracking caller has them: the others would log an empty entity every frame
                tracks = [t for t in states if t.valid]
                self.rec.log(f"camera/{eye}/track", rr.Points2D(
                    [[t.u, t.v] for t in tracks], radii=1.0, colors=[0, 220, 255]))

    def log_joints(self, group: str, positions: dict[str, float]) -> None:
        for name, value in positions.items():
            self.rec.log(f"joints/{group}/{name}", rr.Scalars(float(value)))

    def log_scalar(self, path: str, value: float) -> None:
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
            if joint.joint_type == "fixed":
                continue
            tf = joint.compute_transform(float(value), clamp=False)  # the HAL already enforces limits
            self.rec.log(f"robot/joint_transforms/{joint.name}", tf)

    def close(self) -> None:
        """Flush and disconnect, which writes the .rrd footer. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.rec.flush()
        self.rec.disconnect()


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, np.ndarray):
        return np.array2string(v, precision=3)
    return str(v)
