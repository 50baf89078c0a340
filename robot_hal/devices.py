"""Device interfaces. Each base class does lifecycle checks, limits and clamping once; a backend
overrides a few raw hooks (``_read_positions``, ``_write_goals``, ``_capture``, ...), as python-can's
``BusABC`` does for buses."""

from __future__ import annotations

import logging
import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np

from robot_hal.clock import Clock
from robot_hal.errors import CommandError, LifecycleError
from robot_hal.types import (
    Clamp,
    CommandResult,
    JointSpec,
    MoveResult,
    Region,
    SafetyCounters,
    StereoCameraModel,
    StereoFrame,
    TactileReading,
    WheelOdometry,
)

log = logging.getLogger("robot_hal")

State = Literal["closed", "connected", "enabled"]


class Lifecycle:
    """The robot's state, shared by its devices: closed -> connected -> enabled -> connected -> closed."""

    def __init__(self) -> None:
        self.state: State = "closed"

    def require_connected(self, what: str) -> None:
        if self.state == "closed":
            raise LifecycleError(f"{what}: robot is not connected (call connect() first)")

    def require_enabled(self, what: str) -> None:
        if self.state != "enabled":
            raise LifecycleError(f"{what}: robot is {self.state}, commands need enable() first")


class _Device:
    def __init__(self, clock: Clock, lifecycle: Lifecycle, counters: SafetyCounters):
        self.clock = clock
        self.lifecycle = lifecycle
        self.counters = counters


def _clamp(values: Mapping[str, float], bounds: Mapping[str, tuple[float, float]],
           reason: Literal["limit", "max_step"], requested: Mapping[str, float] | None = None,
           ) -> tuple[dict[str, float], list[Clamp]]:
    """Each value bounded to its ``(low, high)``, and a :class:`Clamp` for every one that changed
    (``requested``: what the caller first asked for, when ``values`` were already clamped once).
    The one clamp of the HAL: every command's limit and step checks go through it."""
    out, clamps = {}, []
    for name, want in values.items():
        low, high = bounds[name]
        value = min(max(float(want), low), high)
        if value != want:
            clamps.append(Clamp(name, float((requested or values)[name]), value, reason))
        out[name] = value
    return out, clamps


def _check_finite(group: str, targets: Mapping[str, float], specs: Mapping[str, JointSpec]) -> None:
    for name, value in targets.items():
        if name not in specs:
            raise CommandError(f"{group}: unknown joint {name!r} (joints: {', '.join(specs)})")
        if not isinstance(value, int | float | np.floating | np.integer) or not math.isfinite(value):
            raise CommandError(f"{group}: joint {name} target must be a finite number, got {value!r}")


class JointGroup(_Device, ABC):
    """Position-controlled joints (the head's pan/tilt, the arm's four joints)."""

    group = "joints"
    # How often the HAL's own loops (``grasp_reflex``) send a step (s); a backend whose control loop
    # runs at another rate sets its own.
    control_period: float = 0.02

    def __init__(self, specs: Sequence[JointSpec], clock: Clock, lifecycle: Lifecycle, counters: SafetyCounters):
        super().__init__(clock, lifecycle, counters)
        self.specs: dict[str, JointSpec] = {s.name: s for s in specs}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.specs)

    # -- raw hooks for backends -------------------------------------------------------------------
    @abstractmethod
    def _read_positions(self) -> dict[str, float]:
        """Present position of every joint of the group (rad)."""

    @abstractmethod
    def _write_goals(self, goals: dict[str, float]) -> None:
        """Send goal positions (rad), already checked against limits and max step."""

    def _set_effort(self, fractions: dict[str, float]) -> None:
        """Limit each joint's torque to a fraction of its full torque (1.0 = full), from now on,
        keeping its goal: what ``move(effort=...)`` needs."""
        raise CommandError(f"{self.group}: this backend cannot limit joint torque (compliant moves)")

    # -- limits ------------------------------------------------------------------------------------
    def _limits(self) -> dict[str, tuple[float, float]]:
        return {n: (s.lower, s.upper) for n, s in self.specs.items()}

    def _count(self, clamps: list[Clamp]) -> None:
        if clamps:
            self.counters.count_clamps(tuple(clamps))
            log.debug("%s: clamped %s", self.group, clamps)

    # -- public API -------------------------------------------------------------------------------
    def read(self) -> dict[str, float]:
        self.lifecycle.require_connected(f"{self.group}.read")
        return self._read_positions()

    def command(self, targets: Mapping[str, float]) -> CommandResult:
        """Send goal positions; each is clamped to its limits and to ``max_step`` from the present
        position. Returns what was sent; every clamp is in the result and counted."""
        self.lifecycle.require_enabled(f"{self.group}.command")
        _check_finite(self.group, targets, self.specs)
        present = self._read_positions()
        limited, clamps = _clamp(targets, self._limits(), "limit")
        steps = {n: (present[n] - self.specs[n].max_step, present[n] + self.specs[n].max_step) for n in limited}
        sent, stepped = _clamp(limited, steps, "max_step", requested=targets)
        clamps += stepped
        self._count(clamps)
        if sent:
            self._write_goals(sent)
        return CommandResult({k: float(v) for k, v in targets.items()}, sent, tuple(clamps))

    def move(self, targets: Mapping[str, float], timeout: float = 5.0, tolerance: float = 0.01,
             period: float = 0.02, stall_s: float = 0.25, effort: float | None = None,
             stall_rad: float = 0.002) -> MoveResult:
        """Move to ``targets`` and wait until there (within ``tolerance`` rad), stalled or timed out.

        A target beyond a limit is clamped (reported once); a long move is split into waypoints of at
        most ``max_step``, so it is not reported as clamped. A stall (no joint moved more than
        ``stall_rad``, about an encoder tick, in ``stall_s``: a gripper closed on a toy, a hand on the
        floor, still creeping as a squeezed contact does) ends the move with ``reached=False``.

        ``effort`` (0 < effort <= 1) makes the move compliant: the moving joints get that fraction
        of their torque, so they give way against an obstacle (a hand lowered onto the floor stops
        there instead of pushing the robot away). However it ends, the joints then hold where they
        stopped and get their full torque back.
        """
        self.lifecycle.require_enabled(f"{self.group}.move")
        _check_finite(self.group, targets, self.specs)
        if effort is None:
            return self._move(targets, timeout, tolerance, period, stall_s, stall_rad)
        if not (isinstance(effort, int | float) and 0 < effort <= 1):
            raise CommandError(f"{self.group}: move effort must be in (0, 1], got {effort!r}")
        names = list(targets)
        self._set_effort({n: float(effort) for n in names})
        try:
            return self._move(targets, timeout, tolerance, period, stall_s, stall_rad)
        finally:
            # Hold first: at full torque the old goal would push on through the obstacle. Where the
            # joints stopped is a goal like any other, so it is limit-checked too.
            present = self._read_positions()
            held, clamps = _clamp({n: present[n] for n in names}, self._limits(), "limit")
            self._count(clamps)
            self._write_goals(held)
            self._set_effort({n: 1.0 for n in names})

    def _move(self, targets: Mapping[str, float], timeout: float, tolerance: float, period: float,
              stall_s: float, stall_rad: float) -> MoveResult:
        goal, clamps = _clamp(targets, self._limits(), "limit")
        self._count(clamps)
        start = self.clock.now()
        last_change = start
        positions = self._read_positions()
        previous = dict(positions)
        while True:
            # Waypoints of at most max_step: a long move is split, not clamped (nothing to report).
            waypoint = {}
            for name, g in goal.items():
                limit = self.specs[name].max_step
                waypoint[name] = positions[name] + max(-limit, min(limit, g - positions[name]))
            self._write_goals(waypoint)
            self.clock.sleep(period)
            positions = self._read_positions()
            now = self.clock.now()
            if all(abs(positions[n] - g) <= tolerance for n, g in goal.items()):
                reached = True
                break
            if any(abs(positions[n] - previous[n]) > stall_rad for n in goal):
                last_change = now
                previous = dict(positions)
            if now - last_change >= stall_s or now - start >= timeout:
                reached = False
                break
        result = CommandResult({k: float(v) for k, v in targets.items()}, goal, tuple(clamps))
        return MoveResult(result, positions, reached, self.clock.now() - start)

    def hold(self) -> CommandResult:
        """Hold the present pose (torque on, no motion): while a person reaches in, for example."""
        return self.command(self.read())


class StereoHead(JointGroup):
    """Pan-tilt head (the paper's j5, j6) carrying two cameras."""

    group = "head"

    @property
    @abstractmethod
    def camera_model(self) -> StereoCameraModel:
        """The rectified stereo model at native resolution."""

    @abstractmethod
    def _capture(self) -> StereoFrame:
        """Left and right image (H x W x 3 uint8 RGB), their clock stamps, and the head's joint
        positions read as close to the grab as the backend can (it knows when its cameras expose)."""

    def capture(self) -> StereoFrame:
        self.lifecycle.require_connected("head.capture")
        return self._capture()


class Arm(JointGroup):
    """Shoulder, elbow, wrist and gripper (j1..j4). Gripper: 0 = closed, larger = more open."""

    group = "arm"

    @abstractmethod
    def _tactile(self) -> TactileReading:
        """Contact of the gripper with an object."""

    def tactile(self) -> TactileReading:
        self.lifecycle.require_connected("arm.tactile")
        return self._tactile()

    def grasp_reflex(self, timeout: float = 2.0, settle: float = 0.0) -> TactileReading:
        """The infant's grasp reflex, for a caretaker who puts a toy between the open fingers: close
        the gripper toward its lower limit, one step (of at most ``max_step``) per control period,
        until touch feels contact or ``timeout`` (s) ran out; then wait ``settle`` s (the squeeze
        builds up) and return what touch says then. Every step is an ordinary ``command``: limited,
        stepped and counted."""
        self.lifecycle.require_enabled("arm.grasp_reflex")
        spec = self.specs["gripper"]
        deadline = self.clock.now() + timeout
        while True:
            present = self._read_positions()["gripper"]
            self.command({"gripper": max(spec.lower, present - spec.max_step)})
            if self._tactile().contact or self.clock.now() >= deadline:
                break
            self.clock.sleep(self.control_period)
        self.clock.sleep(settle)
        return self._tactile()


class WheelBase(_Device, ABC):
    """Two driven wheels ``m1`` (left), ``m2`` (right), velocity-controlled.

    Wheel specs: ``lower``/``upper`` bound the velocity (rad/s), ``max_step`` one ``drive`` increment
    (rad of wheel rotation), ``max_velocity`` the speed ``drive`` uses. A deadman stops the wheels
    when no velocity command came for ``deadman_s``; backends call ``service()`` every control step.
    """

    group = "base"

    def __init__(self, specs: Sequence[JointSpec], clock: Clock, lifecycle: Lifecycle, counters: SafetyCounters,
                 deadman_s: float = 0.2):
        super().__init__(clock, lifecycle, counters)
        self.specs: dict[str, JointSpec] = {s.name: s for s in specs}
        self.deadman_s = deadman_s
        self._last_command: float | None = None
        self._moving = False
        # Held while a velocity is commanded and while the deadman runs, so a backend's own thread
        # (a bus supervisor that stops the wheels) can take it too and never interleaves with them.
        self._lock = threading.RLock()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.specs)

    @abstractmethod
    def _write_velocities(self, velocities: dict[str, float]) -> None:
        """Command wheel velocities (rad/s), already clamped."""

    @abstractmethod
    def _read_odometry(self) -> WheelOdometry:
        """Accumulated wheel rotation and velocity."""

    def odometry(self) -> WheelOdometry:
        self.lifecycle.require_connected("base.odometry")
        return self._read_odometry()

    def set_velocity(self, velocities: Mapping[str, float]) -> CommandResult:
        self.lifecycle.require_enabled("base.set_velocity")
        _check_finite(self.group, velocities, self.specs)
        wanted = {n: float(velocities.get(n, 0.0)) for n in self.names}
        sent, clamps = _clamp(wanted, {n: (s.lower, s.upper) for n, s in self.specs.items()}, "limit")
        if clamps:
            self.counters.count_clamps(tuple(clamps))
        with self._lock:
            self._write_velocities(sent)
            self._last_command = self.clock.now()
            self._moving = any(v != 0.0 for v in sent.values())
        return CommandResult({k: float(v) for k, v in velocities.items()}, sent, tuple(clamps))

    def stop(self) -> None:
        """Zero both wheels. Allowed whenever connected, enabled or not: it is the safe action."""
        if self.lifecycle.state == "closed":
            return
        self._write_velocities({n: 0.0 for n in self.names})
        self._moving = False

    def drive(self, increments: Mapping[str, float], timeout: float = 10.0, period: float = 0.02,
              tolerance: float = 0.02) -> MoveResult:
        """Turn each wheel by an increment (rad) at up to ``max_velocity``, both finishing together, then stop.

        This is the paper's motor-value change ``M_t``. Increments beyond ``max_step`` are clamped
        and reported. Returns the increments actually achieved (from odometry) as ``positions``.
        """
        self.lifecycle.require_enabled("base.drive")
        _check_finite(self.group, increments, self.specs)
        wanted = {n: float(increments.get(n, 0.0)) for n in self.names}
        goal, clamps = _clamp(wanted, {n: (-s.max_step, s.max_step) for n, s in self.specs.items()}, "max_step")
        if clamps:
            self.counters.count_clamps(tuple(clamps))
        start_odo = self._read_odometry().positions
        start = self.clock.now()
        longest = max(abs(g) for g in goal.values())
        done = {n: 0.0 for n in self.names}
        reached = longest <= tolerance
        try:
            while not reached and self.clock.now() - start < timeout:
                odo = self._read_odometry().positions
                done = {n: odo[n] - start_odo[n] for n in self.names}
                remaining = {n: goal[n] - done[n] for n in self.names}
                worst = max(abs(r) for r in remaining.values())
                if worst <= tolerance:
                    reached = True
                    break
                # Common speed so both wheels finish together; slow down over the last radian.
                speed = min(self.specs[n].max_velocity for n in self.names) * min(1.0, max(0.15, worst))
                self.set_velocity({n: speed * remaining[n] / worst for n in self.names})
                self.clock.sleep(period)
        finally:
            self.stop()
        odo = self._read_odometry().positions
        done = {n: odo[n] - start_odo[n] for n in self.names}
        result = CommandResult({k: float(v) for k, v in increments.items()}, goal, tuple(clamps))
        return MoveResult(result, done, reached, self.clock.now() - start)

    def service(self) -> None:
        """Run the deadman check now: a backend's control loop calls this every control step (the
        simulated clock every control period, the serial driver on every bus read)."""
        with self._lock:  # one deadman stop, counted once, whoever calls
            self._service()

    def _service(self) -> None:
        """Deadman: stop the wheels when velocity commands stopped arriving. A backend may extend it
        (calling ``super()._service()``); callers use :meth:`service`."""
        if self._moving and self._last_command is not None and \
                self.clock.now() - self._last_command > self.deadman_s:
            self.stop()
            self.counters.deadman_stops += 1
            log.warning("base: no velocity command for %.3f s, wheels stopped", self.deadman_s)


class Playground(ABC):
    """What a caretaker does for the infant: in sim the backend does it, on hardware an operator.

    ``regions`` names where toys go, in the robot base frame; at least ``"reach"`` (inside the arm's
    reach) and ``"beyond_reach"`` (in view, out of reach).
    """

    regions: Mapping[str, Region]

    @abstractmethod
    def place_in_gripper(self) -> None:
        """Put one toy between the open fingers (the arm then closes on it)."""

    @abstractmethod
    def scatter(self, n: int, region: Region) -> int:
        """Place ``n`` toys in ``region``; returns how many were placed."""

    @abstractmethod
    def remove_toys(self) -> None:
        """Take every toy away."""

    @abstractmethod
    def reset(self) -> None:
        """Toys removed, robot back at its start pose where the backend can do that."""


class Oracle(ABC):
    """Ground truth, simulation only, for evaluation only: the learner must never use it to learn."""

    @abstractmethod
    def toy_positions(self) -> np.ndarray:
        """(N, 3) toy centres in the robot base frame (x forward, y left, z up), metres."""

    @abstractmethod
    def gripper_position(self) -> np.ndarray:
        """(3,) point between the fingertips in the robot base frame."""

    @abstractmethod
    def holding(self, min_lift: float = 0.03) -> bool:
        """A toy touches both fingers and is at least ``min_lift`` above the floor."""
