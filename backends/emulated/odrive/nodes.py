"""ODrive nodes on python-can's virtual bus, so the real driver can be run without hardware.

``OdriveEmulator(channel, node_ids)`` opens ``can.Bus(interface="virtual", channel=channel)`` in the
calling process and, from one thread for all nodes, answers CAN Simple frames like an ODrive axis in
velocity control: a heartbeat (axis error, axis state) and encoder estimates sent cyclically, an
idle / closed-loop state machine, the velocity ramping toward the input velocity, the position
integrating it, and the node's watchdog zeroing the input velocity when Set_Input_Vel stops coming.
Faults are injectable: a node falling silent (unplugged, also scheduled: ``silent_at``) or reporting an
axis error.

Time: on the wall by default (the thread waits for frames at most ``tick`` seconds, then steps).
Given a ``clock`` that schedules (``backends.serial.odrive.timeline.SchedulingClock``, the emulated robot's
host-driven clock), there is no thread: the clock calls the same step every ``tick`` of its time,
the frames the host sent since are handled then, and the cyclic messages go out at their due ticks;
nothing then depends on how fast the host runs.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import can

from backends.serial.odrive import protocol as odrive
from backends.serial.odrive.protocol import AxisState, Cmd, ControlMode, InputMode
from backends.serial.odrive.timeline import SchedulingClock

log = logging.getLogger("backends.emulated.odrive")

CONTROLLER_FAILED = 0x00000200


@dataclass(frozen=True)
class NodeSnapshot:
    """One emulated axis, as the test sees it. Motor units: turns, turns/s."""

    node_id: int
    axis_state: int
    axis_error: int
    control_mode: int
    input_mode: int
    input_vel: float
    vel: float
    pos: float
    silent: bool
    watchdog_expiries: int
    # (time, vel) of every Set_Input_Vel received, oldest first (bounded); the emulator's clock.
    input_log: tuple[tuple[float, float], ...]


@dataclass
class _Node:
    node_id: int
    # The node id in the saved configuration: what the node answers as after a reboot.
    saved_node_id: int | None = None
    axis_state: int = AxisState.IDLE
    axis_error: int = 0
    control_mode: int = ControlMode.VELOCITY
    input_mode: int = InputMode.VEL_RAMP
    input_vel: float = 0.0
    vel: float = 0.0
    pos: float = 0.0
    silent: bool = False
    watchdog_fed: float = 0.0
    watchdog_expired: bool = False
    watchdog_expiries: int = 0
    next_heartbeat: float = 0.0
    next_encoder: float = 0.0
    input_log: deque = field(default_factory=lambda: deque(maxlen=2000))

    def __post_init__(self) -> None:
        if self.saved_node_id is None:
            self.saved_node_id = self.node_id

    def snapshot(self) -> NodeSnapshot:
        return NodeSnapshot(self.node_id, self.axis_state, self.axis_error, self.control_mode,
                            self.input_mode, self.input_vel, self.vel, self.pos, self.silent,
                            self.watchdog_expiries, tuple(self.input_log))


class OdriveEmulator:
    """Emulated ODrive axes ``node_ids`` on virtual CAN ``channel``; ``start()``/``stop()`` or ``with``.

    ``ramp_rate`` (turns/s^2) is the node's vel_ramp_rate; ``watchdog_timeout`` (s, None = off) its
    axis watchdog; ``tick`` the physics step. Periods are in seconds (ODrive defaults: 0.1 and 0.01;
    ``encoder_period=None`` emulates a node whose cyclic encoder message is switched off).
    ``interface`` may name another python-can interface (e.g. "socketcan" on a vcan0) to serve the
    nodes to other processes (wall clock only). ``clock``: a scheduling clock to run on instead of
    the wall (see the module's docstring).
    """

    def __init__(self, channel: str, node_ids: tuple[int, ...] | list[int], *, heartbeat_period: float = 0.1,
                 encoder_period: float | None = 0.01, ramp_rate: float = 50.0,
                 watchdog_timeout: float | None = 0.5, tick: float = 0.002, interface: str = "virtual",
                 clock: SchedulingClock | None = None):
        self.channel = channel
        self.interface = interface
        self.heartbeat_period = heartbeat_period
        self.encoder_period = encoder_period
        self.ramp_rate = ramp_rate
        self.watchdog_timeout = watchdog_timeout
        self.tick = tick
        self.clock = clock
        # node id -> the time (on the emulator's clock) it falls silent: a cable pulled mid-run.
        self.silent_at: dict[int, float] = {}
        for n in node_ids:
            if not 0 <= n <= odrive.MAX_NODE_ID:
                raise ValueError(f"ODrive node id {n} outside 0..{odrive.MAX_NODE_ID}")
        self._nodes = {n: _Node(n) for n in node_ids}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cancel_ticks = None
        self._last = 0.0
        self._bus: can.BusABC | None = None
        self.error: BaseException | None = None

    # -- lifecycle --------------------------------------------------------------------------------
    def start(self) -> OdriveEmulator:
        if self._bus is not None:
            return self
        self._bus = can.Bus(interface=self.interface, channel=self.channel)
        self._stop.clear()
        now = time.monotonic() if self.clock is None else self.clock.now()
        self._last = now
        with self._lock:
            for node in self._nodes.values():
                node.next_heartbeat = node.next_encoder = node.watchdog_fed = now
        if self.clock is not None:
            self._cancel_ticks = self.clock.every(self.tick, self._tick)
        else:
            self._thread = threading.Thread(target=self._run, name=f"odrive-emulator {self.channel}",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread (or the clock's ticks) and close the bus; idempotent."""
        self._stop.set()
        if self._cancel_ticks is not None:
            cancel, self._cancel_ticks = self._cancel_ticks, None
            cancel()
            if self.error is None:  # what the host sent before stopping us (its torque-off) is heard
                self._tick(self.clock.now())
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> OdriveEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- test handles -----------------------------------------------------------------------------
    @property
    def node_ids(self) -> tuple[int, ...]:
        return tuple(self._nodes)

    def node(self, node_id: int) -> NodeSnapshot:
        with self._lock:
            return self._nodes[node_id].snapshot()

    def set_silent(self, node_id: int, silent: bool = True) -> None:
        """A silent node neither sends nor hears anything (cable pulled); its physics and watchdog go on."""
        with self._lock:
            self._nodes[node_id].silent = silent

    def inject_axis_error(self, node_id: int, error: int = CONTROLLER_FAILED) -> None:
        """Raise an axis error: as on an ODrive, the axis drops to idle and the heartbeat reports it."""
        with self._lock:
            node = self._nodes[node_id]
            node.axis_error |= error
            node.axis_state = AxisState.IDLE

    # -- the device -------------------------------------------------------------------------------
    def _run(self) -> None:
        """Wall clock: wait for a frame at most one tick, then step."""
        try:
            while not self._stop.is_set():
                msg = self._bus.recv(timeout=self.tick)
                self._cycle(time.monotonic(), [] if msg is None else [msg])
        except Exception as e:  # noqa: BLE001 - surfaced through .error for the test to see
            self.error = e
            log.exception("ODrive emulator on %s stopped", self.channel)

    def _tick(self, now: float) -> None:
        """Scheduling clock: every frame the host sent since the last tick, then one step."""
        try:
            frames = []
            while (msg := self._bus.recv(timeout=0)) is not None:
                frames.append(msg)
            self._cycle(now, frames)
        except Exception as e:  # noqa: BLE001 - surfaced through .error; the clock must not see it
            self.error = e
            log.exception("ODrive emulator on %s stopped", self.channel)
            self.stop()

    def _cycle(self, now: float, frames: list[can.Message]) -> None:
        with self._lock:
            self._step(now - self._last, now)
            self._last = now
            for msg in frames:
                try:
                    self._handle(msg, now)
                except ValueError as e:  # a malformed frame: an ODrive ignores it, so do we
                    log.warning("ODrive emulator: %s", e)
            out = self._due_messages(now)
        for frame in out:
            self._bus.send(frame)

    def _step(self, dt: float, now: float) -> None:
        for node_id, at in list(self.silent_at.items()):
            if now >= at and node_id in self._nodes:
                del self.silent_at[node_id]
                self._nodes[node_id].silent = True
                log.info("ODrive emulator: node %d silent (scheduled at %.2f s)", node_id, at)
        for node in self._nodes.values():
            closed = node.axis_state == AxisState.CLOSED_LOOP_CONTROL
            if closed and self.watchdog_timeout is not None and not node.watchdog_expired \
                    and now - node.watchdog_fed > self.watchdog_timeout:
                node.watchdog_expired = True
                node.watchdog_expiries += 1
                node.input_vel = 0.0
            target = node.input_vel if closed and node.control_mode == ControlMode.VELOCITY else 0.0
            if closed and node.input_mode == InputMode.PASSTHROUGH:
                new = target
            else:  # ramped input, and an idle motor coasting to rest
                step = self.ramp_rate * dt
                new = node.vel + max(-step, min(step, target - node.vel))
            node.pos += 0.5 * (node.vel + new) * dt
            node.vel = new

    def _handle(self, msg: can.Message, now: float) -> None:
        if msg.is_extended_id or msg.is_error_frame:
            return
        node_id, cmd = odrive.split_id(msg.arbitration_id)
        node = self._nodes.get(node_id)
        if node is None or node.silent:
            return
        if cmd == Cmd.SET_INPUT_VEL:
            node.input_vel, _ = odrive.decode_input_vel(msg.data)
            node.watchdog_fed, node.watchdog_expired = now, False
            node.input_log.append((now, node.input_vel))
        elif cmd == Cmd.SET_AXIS_STATE:
            state = odrive.decode_axis_state(msg.data)
            if state == AxisState.CLOSED_LOOP_CONTROL:
                if node.axis_error == 0:  # an ODrive refuses to arm while an error is latched
                    node.axis_state = AxisState.CLOSED_LOOP_CONTROL
                    node.watchdog_fed, node.watchdog_expired = now, False
            elif state == AxisState.IDLE:
                node.axis_state = AxisState.IDLE
            else:
                log.debug("node %d: axis state %d not emulated", node_id, state)
        elif cmd == Cmd.SET_CONTROLLER_MODE:
            node.control_mode, node.input_mode = odrive.decode_controller_mode(msg.data)
        elif cmd == Cmd.CLEAR_ERRORS:
            node.axis_error = 0
        elif cmd == Cmd.ESTOP:
            node.axis_error |= odrive.ESTOP_REQUESTED
            node.axis_state = AxisState.IDLE
        elif cmd == Cmd.SET_AXIS_NODE_ID:
            new_id = odrive.decode_node_id(msg.data)
            if not 0 <= new_id <= odrive.MAX_NODE_ID or (new_id in self._nodes and new_id != node_id):
                log.warning("node %d: Set_Axis_Node_ID %d refused (out of range, or taken: two nodes of one "
                            "id are not emulated)", node_id, new_id)
                return
            del self._nodes[node_id]
            node.node_id = new_id
            self._nodes[new_id] = node
        elif cmd == Cmd.REBOOT:
            action = odrive.decode_reboot_action(msg.data)
            if action == odrive.RebootAction.SAVE_CONFIGURATION:
                node.saved_node_id = node.node_id
            elif action == odrive.RebootAction.ERASE_CONFIGURATION:
                log.debug("node %d: erase configuration not emulated (rebooted only)", node_id)
            # It comes back as its saved configuration says, at rest and idle.
            fresh = _Node(node.saved_node_id, next_heartbeat=now, next_encoder=now, watchdog_fed=now,
                          silent=node.silent)
            fresh.input_log = node.input_log
            del self._nodes[node_id]
            self._nodes[fresh.node_id] = fresh

    def _due_messages(self, now: float) -> list[can.Message]:
        out = []
        for node in self._nodes.values():
            if now >= node.next_heartbeat:
                node.next_heartbeat = _next(node.next_heartbeat, self.heartbeat_period, now)
                if not node.silent:
                    out.append(odrive.heartbeat(node.node_id, node.axis_error, node.axis_state))
            if self.encoder_period is not None and now >= node.next_encoder:
                node.next_encoder = _next(node.next_encoder, self.encoder_period, now)
                if not node.silent:
                    out.append(odrive.encoder_estimates(node.node_id, node.pos, node.vel))
        return out


def _next(due: float, period: float, now: float) -> float:
    """The next cyclic deadline; after a stall, restart from now instead of sending a burst."""
    due += period
    return due if due > now else now + period
