"""The two driven wheels as ODrive axes on CAN, behind ``robot_hal.WheelBase``.

The robot that owns the base calls ``connect()`` / ``enable()`` / ``disable()`` / ``close()`` from its
own lifecycle hooks::

    cfg = robot_hal.configfile.build(CanConfig, toml["can"], source=str(path), key="can")
    base = OdriveWheelBase(cfg, description.specs("wheels"), clock, lifecycle, counters,
                           deadman_s=description.deadman_s)

``_service()`` (the HAL deadman) is also safe to call from the owner's control loop: it takes the
same lock as the supervisor.

Safety, on the host side (the ODrive's own watchdog is assumed configured on each node): a
supervisor runs every ``supervisor_period_s`` and
1. applies the HAL deadman: zero velocity when no command came for ``deadman_s``;
2. repeats the setpoint every ``keepalive_s`` (zero once stopped), so each node's watchdog stays fed
   whatever the caller's command rate, while the deadman alone decides how long a velocity lasts;
3. treats as a fault a node whose heartbeat or encoder estimates are older than
   ``heartbeat_timeout_s``, that reports an axis error, or that left closed loop while enabled:
   wheels commanded to zero, the fault latched and raised as DeviceFaultError on the next command
   or odometry read. Only ``close()`` and a new ``connect()`` (which clears errors) clear it.

Time: on a wall clock (``robot_hal.WallClock``) the supervisor is a thread and a ``can.Notifier``
feeds the tracker, as on the real robot. On a scheduling clock (``timeline.SchedulingClock``: the
emulated robot's host-driven one) nothing waits on the wall: the clock runs the supervisor at its
due times, and the bus is drained in the caller's thread whenever the driver looks at the nodes, so
heartbeat ages, the keep-alive and the deadman are exact in emulated time however busy the host is.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence

import can

from backends.serial.odrive import protocol as odrive
from backends.serial.odrive.config import CanConfig, open_bus
from backends.serial.odrive.doctor import NodeStatus, node_status
from backends.serial.odrive.protocol import AxisState, ControlMode, InputMode
from backends.serial.odrive.timeline import SchedulingClock
from backends.serial.odrive.tracker import NodeTracker
from robot_hal import (
    Clock,
    DeviceFaultError,
    HalConnectionError,
    HalError,
    JointSpec,
    Lifecycle,
    SafetyCounters,
    WheelBase,
    WheelOdometry,
)

log = logging.getLogger("backends.serial.odrive")

_INPUT_MODES = {"vel_ramp": InputMode.VEL_RAMP, "passthrough": InputMode.PASSTHROUGH}
_SEND_TIMEOUT_S = 0.05


class OdriveWheelBase(WheelBase):
    """Wheels ``m1`` (left) and ``m2`` (right) on ODrive nodes; velocities in rad/s of the wheel."""

    def __init__(self, config: CanConfig, specs: Sequence[JointSpec], clock: Clock, lifecycle: Lifecycle,
                 counters: SafetyCounters, deadman_s: float = 0.2):
        super().__init__(specs, clock, lifecycle, counters, deadman_s)
        if tuple(self.specs) != tuple(config.motors):
            raise ValueError(f"wheel specs {tuple(self.specs)} do not match CAN motors "
                             f"{tuple(config.motors)}")
        self.config = config
        # Motor turns per radian of wheel rotation, sign included: the one unit-conversion seam.
        self._turns_per_rad = {m.name: config.gear_ratio * m.direction / (2 * math.pi)
                               for m in config.motors.values()}
        # The base's _lock serialises everything that sends velocities: the caller's commands and the
        # supervisor's stops (which take it too).
        self._bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None
        self._tracker: NodeTracker | None = None
        self._supervisor: threading.Thread | None = None
        self._scheduled = isinstance(clock, SchedulingClock)
        self._cancel_supervisor: Callable[[], None] | None = None
        self._halt = threading.Event()
        self._offsets: dict[str, float] = {}
        self._enabled = False
        self._fault: tuple[str, str] | None = None
        # Last Set_Input_Vel per node (motor turns/s) and when any was sent: the keep-alive repeats it.
        self._setpoint = {n: 0.0 for n in config.node_ids}
        self._last_sent = 0.0

    # -- lifecycle --------------------------------------------------------------------------------
    def connect(self) -> None:
        """Open the bus, find every node's heartbeat, clear errors, set velocity control. No torque."""
        if self._bus is not None:
            return
        # Drained without waiting (scheduling clock), a receive ends at the first frame an acceptance
        # filter drops: the tracker's own filter then does the work.
        bus = open_bus(self.config, only_motors=not self._scheduled)
        tracker = NodeTracker(self.config.node_ids, now=self.clock.now)
        try:
            # A short receive timeout bounds how long close() waits for the Notifier thread.
            notifier = None if self._scheduled else can.Notifier(bus, [tracker], timeout=0.05)
        except Exception as e:
            bus.shutdown()
            raise HalConnectionError(f"{self.config.where}: cannot listen ({e})") from e
        self._bus, self._notifier, self._tracker = bus, notifier, tracker
        self._fault = None
        try:
            self._await_nodes()
        except BaseException:
            self._release_bus()
            raise
        self._halt.clear()
        if self._scheduled:
            self._cancel_supervisor = self.clock.every(self.config.supervisor_period_s,
                                                       lambda t: self._supervise_safely())
            return
        self._supervisor = threading.Thread(target=self._supervise_loop, daemon=True,
                                            name=f"odrive supervisor {bus.channel_info}")
        self._supervisor.start()

    def enable(self) -> None:
        """Closed loop control on every node, confirmed by their heartbeats; velocity zero."""
        tracker = self._require_bus("enable")
        self._catch_up()
        self._raise_fault()
        if self._enabled:
            return
        seq = {n: tracker.seq(n)[0] for n in self.config.node_ids}
        with self._lock:
            try:
                for n in self.config.node_ids:
                    self._send(odrive.set_input_vel(n, 0.0))
                    self._send(odrive.set_axis_state(n, AxisState.CLOSED_LOOP_CONTROL))
            except HalError:
                self._idle_all_quietly()  # never leave some nodes armed
                raise

        def armed(n: int) -> bool:
            hb = tracker.heartbeat(n)
            return hb is not None and hb.seq > seq[n] and hb.value.axis_state == AxisState.CLOSED_LOOP_CONTROL

        t = self.config.state_timeout_s
        if not self._wait_for(lambda: all(armed(n) for n in self.config.node_ids), t):
            self._idle_all_quietly()
            self._raise_bus_error()
            node = next(n for n in self.config.node_ids if not armed(n))
            raise DeviceFaultError(self.config.node_name(node), f"did not enter closed loop control within "
                                   f"{t:.2f} s ({self._describe(node)})")
        with self._lock:
            if self._fault:  # a node failed while arming
                self._idle_all_quietly()
                self._raise_fault()
            self._enabled = True
            self._last_command = self.clock.now()

    def disable(self) -> None:
        """Zero velocity, then idle (torque off) on every node; every node is tried before raising."""
        with self._lock:
            self._enabled = False
            self._moving = False
            if self._bus is None:
                return
            self._catch_up()
            first: HalError | None = None
            for n in self.config.node_ids:
                for msg in (odrive.set_input_vel(n, 0.0), odrive.set_axis_state(n, AxisState.IDLE)):
                    try:
                        self._send(msg)
                    except HalError as e:
                        first = first or e
        if first is not None:
            raise first

    def close(self) -> None:
        """Stop the supervisor, idle the nodes, shut down the Notifier and then the bus; idempotent."""
        self._halt.set()
        if self._cancel_supervisor is not None:
            self._cancel_supervisor()
            self._cancel_supervisor = None
        if self._supervisor is not None:
            if self._supervisor is not threading.current_thread():
                self._supervisor.join(timeout=1.0)
            self._supervisor = None
        if self._bus is None:
            return
        try:
            self.disable()
        except HalError as e:
            log.error("%s: torque off at close failed: %s", self.config.where, e)
        self._release_bus()

    @property
    def fault(self) -> DeviceFaultError | None:
        """The latched fault, if any (also raised by the next command or odometry read)."""
        return DeviceFaultError(*self._fault) if self._fault else None

    def node_status(self) -> list[NodeStatus]:
        """What each node last reported (for ``devlearn doctor`` on a connected robot)."""
        tracker = self._require_bus("node_status")
        self._catch_up()
        now = self.clock.now()
        return [node_status(tracker, self.config, n, now) for n in self.config.node_ids]

    # -- HAL hooks --------------------------------------------------------------------------------
    def _write_velocities(self, velocities: dict[str, float]) -> None:
        with self._lock:
            moving = any(v != 0.0 for v in velocities.values())
            if self._bus is None:
                if moving:
                    raise HalConnectionError(f"{self.config.where}: bus not open (connect() first)")
                return
            self._catch_up()
            if moving and self._fault:
                self._zero_all_quietly()
                self._raise_fault()
            for wheel, v in velocities.items():
                node = self.config.motors[wheel].node_id
                self._send(odrive.set_input_vel(node, v * self._turns_per_rad[wheel]))

    def _read_odometry(self) -> WheelOdometry:
        tracker = self._require_bus("odometry")
        self._catch_up()
        self._raise_fault()
        positions, velocities, stamps = {}, {}, []
        for wheel, motor in self.config.motors.items():
            enc = tracker.encoder(motor.node_id)
            k = self._turns_per_rad[wheel]
            positions[wheel] = (enc.value.pos - self._offsets[wheel]) / k
            velocities[wheel] = enc.value.vel / k
            stamps.append(enc.stamp)
        return WheelOdometry(positions, velocities, min(stamps))

    # -- connect helpers --------------------------------------------------------------------------
    def _await_nodes(self) -> None:
        tracker, cfg, t = self._tracker, self.config, self.config.connect_timeout_s
        nodes = cfg.node_ids
        self._wait_for(lambda: all(tracker.heartbeat(n) for n in nodes), t)
        self._raise_bus_error()
        missing = [cfg.node_name(n) for n in nodes if tracker.heartbeat(n) is None]
        if missing:
            raise HalConnectionError(f"{cfg.where}: no heartbeat from {', '.join(missing)} within {t:.2f} s "
                                     "(powered? node id? bit rate?)")
        seq = {n: tracker.seq(n)[0] for n in nodes}
        input_mode = _INPUT_MODES[cfg.input_mode]
        for n in nodes:
            self._send(odrive.set_input_vel(n, 0.0))
            if tracker.heartbeat(n).value.axis_state != AxisState.IDLE:  # connected means torque off
                self._send(odrive.set_axis_state(n, AxisState.IDLE))
            self._send(odrive.clear_errors(n))
            self._send(odrive.set_controller_mode(n, ControlMode.VELOCITY, input_mode))

        def clean(n: int) -> bool:
            hb = tracker.heartbeat(n)
            return hb.seq > seq[n] and hb.value.axis_error == 0

        if not self._wait_for(lambda: all(clean(n) for n in nodes), t):
            self._raise_bus_error()
            node = next(n for n in nodes if not clean(n))
            if tracker.heartbeat(node).seq <= seq[node]:
                raise HalConnectionError(f"{cfg.where}: {cfg.node_name(node)} stopped sending heartbeats")
            error = odrive.describe_axis_error(tracker.heartbeat(node).value.axis_error)
            raise DeviceFaultError(cfg.node_name(node), f"axis error {error} persists after Clear_Errors")
        if not self._wait_for(lambda: all(tracker.encoder(n) for n in nodes), t):
            self._raise_bus_error()
            missing = [cfg.node_name(n) for n in nodes if tracker.encoder(n) is None]
            raise HalConnectionError(f"{cfg.where}: no encoder estimates from {', '.join(missing)} within "
                                     f"{t:.2f} s (is the node's cyclic encoder message enabled?)")
        self._offsets = {w: tracker.encoder(m.node_id).value.pos for w, m in cfg.motors.items()}

    # -- supervisor -------------------------------------------------------------------------------
    def _supervise_loop(self) -> None:
        while not self._halt.wait(self.config.supervisor_period_s):
            self._supervise_safely()

    def _supervise_safely(self) -> None:
        try:
            self._supervise()
        except Exception as e:  # noqa: BLE001 - the supervisor must outlive one bad cycle
            log.exception("CAN supervisor cycle failed")
            with self._lock:
                self._fault = self._fault or (self.config.where, f"supervisor: {type(e).__name__}: {e}")

    def _supervise(self) -> None:
        with self._lock:
            if self._bus is None:  # closed between the timer's due time and now
                return
            self._catch_up()
            if self._fault is None:
                self._fault = self._health(self.clock.now())
                if self._fault:
                    log.error("%s: %s; wheels stopped", *self._fault)
                    self._zero_all_quietly()
                    self._moving = False
            self._service()  # the HAL deadman: zero once commands stop for deadman_s
            # Repeat the setpoint (zero once stopped) so each node's watchdog stays fed whatever the
            # caller's command rate, while the deadman alone decides how long a velocity lasts.
            if self.clock.now() - self._last_sent >= self.config.keepalive_s:
                try:
                    for n, v in self._setpoint.items():
                        self._send(odrive.set_input_vel(n, v))
                except HalError as e:
                    log.error("%s", e)

    def _health(self, now: float) -> tuple[str, str] | None:
        tracker, cfg = self._tracker, self.config
        if tracker.bus_error is not None:
            return cfg.where, f"bus error: {tracker.bus_error}"
        limit = cfg.heartbeat_timeout_s
        for n in cfg.node_ids:
            hb, enc = tracker.heartbeat(n), tracker.encoder(n)
            if now - hb.stamp > limit:
                age = now - hb.stamp
                return cfg.node_name(n), (f"silent: no heartbeat for {age:.3f} s (timeout {limit:.3f} s): "
                                          "check its power, the CAN wiring and its termination")
            if hb.value.axis_error:
                return cfg.node_name(n), f"axis error {odrive.describe_axis_error(hb.value.axis_error)}"
            if self._enabled and hb.value.axis_state != AxisState.CLOSED_LOOP_CONTROL:
                return cfg.node_name(n), f"left closed loop control while enabled ({self._describe(n)})"
            if now - enc.stamp > limit:
                return cfg.node_name(n), f"no encoder estimates for {now - enc.stamp:.3f} s"
        return None

    # -- small helpers ----------------------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        try:
            self._bus.send(msg, timeout=_SEND_TIMEOUT_S)
        except can.CanError as e:
            node, cmd = odrive.split_id(msg.arbitration_id)
            raise HalConnectionError(f"{self.config.where}: sending {odrive.Cmd(cmd).name} to "
                                     f"{self.config.node_name(node)} failed ({e})") from e
        node, cmd = odrive.split_id(msg.arbitration_id)
        if cmd == odrive.Cmd.SET_INPUT_VEL:
            self._setpoint[node] = odrive.decode_input_vel(msg.data)[0]
            self._last_sent = self.clock.now()

    def _catch_up(self) -> None:
        """On a scheduling clock: run what is due by now (the nodes' ticks, supervisor cycles) and
        take in every frame the nodes sent. On the wall the Notifier and the supervisor do it."""
        if self._scheduled and self._bus is not None:
            self.clock.now()
            self._tracker.drain(self._bus)

    def _wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Until ``predicate()`` holds or ``timeout`` s pass on the clock (a scheduling clock is slept
        in supervisor periods: time moves only so)."""
        tracker = self._tracker
        if not self._scheduled:
            return tracker.wait_for(predicate, timeout)
        end = self.clock.now() + timeout
        while True:
            self._catch_up()
            if predicate() or tracker.bus_error is not None:
                return predicate()
            if self.clock.now() >= end:
                return False
            self.clock.sleep(self.config.supervisor_period_s)

    def _zero_all_quietly(self) -> None:
        for n in self.config.node_ids:
            try:
                self._send(odrive.set_input_vel(n, 0.0))
            except HalError as e:
                log.error("%s", e)

    def _idle_all_quietly(self) -> None:
        for n in self.config.node_ids:
            try:
                self._send(odrive.set_input_vel(n, 0.0))
                self._send(odrive.set_axis_state(n, AxisState.IDLE))
            except HalError as e:
                log.error("%s", e)

    def _describe(self, node: int) -> str:
        hb = self._tracker.heartbeat(node)
        if hb is None:
            return "no heartbeat"
        return f"{odrive.describe_axis_state(hb.value.axis_state)}, axis error " \
               f"{odrive.describe_axis_error(hb.value.axis_error)}"

    def _require_bus(self, what: str) -> NodeTracker:
        if self._tracker is None:
            raise HalConnectionError(f"{self.config.where}: {what}: bus not open (connect() first)")
        return self._tracker

    def _raise_fault(self) -> None:
        if self._fault:
            raise DeviceFaultError(*self._fault)

    def _raise_bus_error(self) -> None:
        if self._tracker is not None and self._tracker.bus_error is not None:
            e = self._tracker.bus_error
            raise HalConnectionError(f"{self.config.where}: bus error ({e})") from e

    def _release_bus(self) -> None:
        notifier, bus = self._notifier, self._bus
        self._notifier = self._bus = self._tracker = None
        self._enabled = False
        if notifier is not None:
            notifier.stop(timeout=1.0)  # before the bus: its thread must not recv() on a closed bus
        if bus is not None:
            bus.shutdown()
