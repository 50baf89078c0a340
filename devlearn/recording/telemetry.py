"""The sink the learner emits records to (visualisation as a subscriber).

Learning code calls a :class:`Sink`; :class:`NullSink` drops everything, :class:`MemorySink`
keeps every call for tests, and ``devlearn.recording.rerun_sink.RerunSink`` (with ``rerun_link``,
the only modules importing rerun) turns the records into a Rerun recording. Paths are "/"-separated entity-like names,
e.g. ``"train/R1/mae"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from robot_hal import StereoFrame

Level = Literal["TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL"]


class Sink:
    """Base sink: every method is a no-op, so a subclass overrides only what it shows.

    ``set_time`` stamps the records that follow with simulation/clock seconds and a step counter;
    ``set_epoch`` with the global epoch (counted across stages, set by the LCAS scheduler) and
    ``begin_try`` starts the next try (of a sample collection or an evaluation trial) and
    ``end_try`` says how it ended: the game it was part of, the constraint lifted for it, its outcome
    (``"sample"``, ``"success"`` or why not) and what it gave (the sample's fields, by name), so that
    the recording holds every try whole (``devlearn export`` reads them back); with a fleet, which
    robot played it (0 is the driver's; None: the run has one robot).
    ``log_stereo`` takes a frame and, per eye, the detections drawn on it (a ``(left, right)``
    pair of ``Detection | None`` or lists of them). Joint positions are radians by joint name.
    """

    def set_time(self, sim_s: float, step: int) -> None:
        pass

    def set_epoch(self, epoch: int) -> None:
        pass

    def begin_try(self) -> None:
        pass

    def end_try(self, game: str, constraint: str, outcome: str, sample: dict[str, Any] | None = None,
                robot: int | None = None) -> None:
        pass

    def describe_robot(self, robot: Any) -> None:
        """Static facts a viewer needs (model, cameras, wheels); called once the robot is connected."""

    def log_odometry(self, positions: dict[str, float]) -> None:
        """Accumulated wheel angles (rad) by wheel name."""

    def log_chassis_reset(self) -> None:
        """The caretaker put the robot back at its start pose (``playground.reset()``), which wheel
        odometry cannot see: dead reckoning starts again from there."""

    def log_stereo(self, frame: StereoFrame, detections: Sequence[Any] = ()) -> None:
        pass

    def log_track(self, frame: StereoFrame, points: Sequence[tuple[float, float]], sigma_px: float) -> None:
        """The fixation filter's estimate after ``frame``: each eye's (u, v) in that frame's pixels,
        and its standard deviation (px)."""

    def log_joints(self, group: str, positions: dict[str, float]) -> None:
        pass

    def log_scalar(self, path: str, value: float) -> None:
        pass

    def log_event(self, text: str, level: Level = "INFO") -> None:
        pass

    def log_points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        pass

    def log_grasp(self, attempt: dict[str, Any]) -> None:
        pass

    def log_robot_model(self, urdf_path: str | Path) -> None:
        pass

    def log_robot_pose(self, joints: dict[str, float]) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class NullSink(Sink):
    """Drops every record."""


@dataclass(frozen=True)
class Record:
    """One call made on a :class:`MemorySink`, with the time set when it was made."""

    kind: str
    args: tuple
    sim_s: float | None
    step: int | None
    epoch: int | None = None
    try_: int | None = None


class MemorySink(Sink):
    """Keeps every call as a :class:`Record`, for tests and for reports built after a run."""

    def __init__(self) -> None:
        self.records: list[Record] = []
        self.closed = False
        self._time: tuple[float | None, int | None] = (None, None)
        self._epoch: int | None = None
        self._try: int | None = None
        self.tries = 0

    def _add(self, kind: str, *args: Any) -> None:
        if self.closed:
            raise RuntimeError(f"MemorySink: {kind} logged after close()")
        self.records.append(Record(kind, args, *self._time, self._epoch, self._try))

    def set_time(self, sim_s: float, step: int) -> None:
        self._time = (float(sim_s), int(step))

    def set_epoch(self, epoch: int) -> None:
        self._epoch, self._try = int(epoch), None

    def begin_try(self) -> None:
        self.tries += 1
        self._try = self.tries

    def end_try(self, game: str, constraint: str, outcome: str, sample: dict[str, Any] | None = None,
                robot: int | None = None) -> None:
        self._add("end_try", game, constraint, outcome, dict(sample or {}), robot)

    def log_odometry(self, positions: dict[str, float]) -> None:
        self._add("odometry", dict(positions))

    def log_chassis_reset(self) -> None:
        self._add("chassis_reset")

    def log_stereo(self, frame: StereoFrame, detections: Sequence[Any] = ()) -> None:
        self._add("stereo", frame, tuple(detections))

    def log_track(self, frame: StereoFrame, points: Sequence[tuple[float, float]], sigma_px: float) -> None:
        self._add("track", frame, tuple(points), sigma_px)

    def log_joints(self, group: str, positions: dict[str, float]) -> None:
        self._add("joints", group, dict(positions))

    def log_scalar(self, path: str, value: float) -> None:
        self._add("scalar", path, float(value))

    def log_event(self, text: str, level: Level = "INFO") -> None:
        self._add("event", text, level)

    def log_points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        self._add("points", path, np.array(points, dtype=float), None if colors is None else np.array(colors))

    def log_grasp(self, attempt: dict[str, Any]) -> None:
        self._add("grasp", dict(attempt))

    def log_robot_model(self, urdf_path: str | Path) -> None:
        self._add("robot_model", str(urdf_path))

    def log_robot_pose(self, joints: dict[str, float]) -> None:
        self._add("robot_pose", dict(joints))

    def close(self) -> None:
        self.closed = True

    # Queries used by tests.
    def of(self, kind: str) -> list[Record]:
        return [r for r in self.records if r.kind == kind]

    def events(self) -> list[str]:
        return [r.args[0] for r in self.of("event")]

    def scalars(self, path: str) -> list[float]:
        return [r.args[1] for r in self.of("scalar") if r.args[0] == path]


class TeeSink(Sink):
    """Hands every record to several sinks (a terminal progress view and a recording, say)."""

    def __init__(self, sinks: Sequence[Sink]) -> None:
        self.sinks = list(sinks)

    def _each(self, method: str, *args: Any) -> None:
        for sink in self.sinks:
            getattr(sink, method)(*args)

    def set_time(self, sim_s: float, step: int) -> None:
        self._each("set_time", sim_s, step)

    def set_epoch(self, epoch: int) -> None:
        self._each("set_epoch", epoch)

    def begin_try(self) -> None:
        self._each("begin_try")

    def end_try(self, game: str, constraint: str, outcome: str, sample: dict[str, Any] | None = None,
                robot: int | None = None) -> None:
        self._each("end_try", game, constraint, outcome, sample, robot)

    def describe_robot(self, robot: Any) -> None:
        self._each("describe_robot", robot)

    def log_odometry(self, positions: dict[str, float]) -> None:
        self._each("log_odometry", positions)

    def log_chassis_reset(self) -> None:
        self._each("log_chassis_reset")

    def log_stereo(self, frame: StereoFrame, detections: Sequence[Any] = ()) -> None:
        self._each("log_stereo", frame, detections)

    def log_joints(self, group: str, positions: dict[str, float]) -> None:
        self._each("log_joints", group, positions)

    def log_scalar(self, path: str, value: float) -> None:
        self._each("log_scalar", path, value)

    def log_event(self, text: str, level: Level = "INFO") -> None:
        self._each("log_event", text, level)

    def log_points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        self._each("log_points", path, points, colors)

    def log_grasp(self, attempt: dict[str, Any]) -> None:
        self._each("log_grasp", attempt)

    def log_robot_model(self, urdf_path: str | Path) -> None:
        self._each("log_robot_model", urdf_path)

    def log_robot_pose(self, joints: dict[str, float]) -> None:
        self._each("log_robot_pose", joints)

    def close(self) -> None:
        self._each("close")


def counts_in_words(counts: dict[str, int], none: str = "none") -> str:
    """``{"could not fixate": 3, "dropped the toy": 1}`` as ``3 could not fixate, 1 dropped the toy``."""
    items = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{n} {what}" for what, n in items) if items else none
