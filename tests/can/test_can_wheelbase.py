"""The real ODrive wheel driver against emulated nodes on python-can's virtual bus, both on one
host-driven clock (conftest): every duration below is emulated time, exact whatever the machine's load."""

from __future__ import annotations

import contextlib
import math
import threading
import time
import uuid

import can
import pytest

from backends.emulated.clock import HostClock
from backends.emulated.odrive import OdriveEmulator
from backends.serial.odrive import CanConfig
from backends.serial.odrive import protocol as odrive
from backends.serial.odrive.protocol import AxisState, ControlMode, InputMode
from robot_hal import DeviceFaultError, HalConnectionError
from robot_hal.configfile import build


def hold_velocity(base, velocities: dict, seconds: float, period: float = 0.02) -> None:
    """Keep commanding like a control loop does (the deadman needs fresh commands)."""
    end = base.clock.now() + seconds
    while base.clock.now() < end:
        base.set_velocity(velocities)
        base.clock.sleep(period)


def test_connect_finds_heartbeats_and_sets_velocity_control(base, emulator, h):
    statuses = base.node_status()
    assert [s.node_id for s in statuses] == [h.LEFT, h.RIGHT]
    assert [s.wheel for s in statuses] == ["m1", "m2"]
    for s in statuses:
        assert s.heartbeat_seen and s.axis_error == 0 and s.axis_state == AxisState.IDLE
        assert s.heartbeat_age_s < 2 * h.HEARTBEAT_PERIOD
    for node in (h.LEFT, h.RIGHT):
        snap = emulator.node(node)
        assert (snap.control_mode, snap.input_mode) == (ControlMode.VELOCITY, InputMode.VEL_RAMP)
        assert snap.axis_state == AxisState.IDLE  # connected: no torque yet
    odo = base.odometry()
    assert odo.positions == {"m1": 0.0, "m2": 0.0}


def test_connect_clears_a_latched_error(emulator, config, h):
    emulator.inject_axis_error(h.RIGHT)
    b = h.make_base(config)
    try:
        b.connect()
        assert emulator.node(h.RIGHT).axis_error == 0
        assert all(s.axis_error == 0 for s in b.node_status())
    finally:
        b.close()


def test_missing_node_at_connect_names_it(channel, h):
    baseline = set(threading.enumerate())
    config = build(CanConfig, h.can_table(channel, connect_timeout_s=0.2), source="test.toml", key="can")
    with OdriveEmulator(channel, (h.LEFT,), heartbeat_period=h.HEARTBEAT_PERIOD, clock=h.clock):
        b = h.make_base(config)
        start = h.clock.now()
        with pytest.raises(HalConnectionError) as info:
            b.connect()
        elapsed = h.clock.now() - start
        b.close()
    message = str(info.value)
    assert f"ODrive node {h.RIGHT} (m2)" in message and f"node {h.LEFT}" not in message
    assert message.startswith(f"CAN {channel} (virtual): no heartbeat")
    assert 0.2 <= elapsed <= 0.2 + config.supervisor_period_s + 1e-9  # waited the timeout, no more
    assert h.wait_until(lambda: set(threading.enumerate()) <= baseline, 1.0) is not None


def test_node_without_encoder_messages_fails_connect(channel, config, h):
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD, encoder_period=None,
                        clock=h.clock):
        b = h.make_base(config)
        expected = rf"no encoder estimates from ODrive node {h.LEFT} \(m1\), ODrive node {h.RIGHT} \(m2\)"
        with pytest.raises(HalConnectionError, match=expected):
            b.connect()
        b.close()


def test_enable_enters_closed_loop_and_disable_idles(base, emulator, h):
    base.enable()
    assert all(emulator.node(n).axis_state == AxisState.CLOSED_LOOP_CONTROL for n in (h.LEFT, h.RIGHT))
    base.disable()
    assert h.wait_until(lambda: all(emulator.node(n).axis_state == AxisState.IDLE for n in (h.LEFT, h.RIGHT)),
                        0.2) is not None


def test_velocity_moves_encoders_at_that_speed_with_mirrored_signs(enabled, emulator, h):
    w = 2.0  # rad/s of both wheels: straight ahead
    hold_velocity(enabled, {"m1": w, "m2": w}, 0.25)
    motor = w * h.GEAR / (2 * math.pi)  # turns/s
    left, right = emulator.node(h.LEFT), emulator.node(h.RIGHT)
    assert left.input_vel == pytest.approx(motor, rel=1e-5)
    assert right.input_vel == pytest.approx(-motor, rel=1e-5)  # right motor mounted mirrored
    assert left.vel == pytest.approx(motor, rel=1e-3) and right.vel == pytest.approx(-motor, rel=1e-3)
    odo0 = enabled.odometry()
    assert odo0.velocities["m1"] == pytest.approx(w, rel=0.01)
    assert odo0.velocities["m2"] == pytest.approx(w, rel=0.01)
    hold_velocity(enabled, {"m1": w, "m2": w}, 0.2)
    odo1 = enabled.odometry()
    dt = odo1.stamp - odo0.stamp
    for wheel in ("m1", "m2"):
        rate = (odo1.positions[wheel] - odo0.positions[wheel]) / dt
        assert rate == pytest.approx(w, rel=0.1), f"{wheel} turned at {rate:.3f} rad/s"
    enabled.stop()


def test_drive_turns_each_wheel_by_the_increment(enabled, h):
    goal = {"m1": 1.5, "m2": -0.75}
    result = enabled.drive(goal, timeout=3.0)
    assert result.reached
    h.clock.sleep(0.1)  # the wheels come to rest on the node's ramp
    rest = enabled.odometry()
    for wheel, want in goal.items():
        assert result.positions[wheel] == pytest.approx(want, abs=0.04)
        assert rest.positions[wheel] == pytest.approx(want, abs=0.05)
        assert abs(rest.velocities[wheel]) < 0.02
    # Both wheels were driven proportionally: they finish together.
    assert result.elapsed_s < 1.5


@pytest.mark.parametrize("deadman_s", [0.1, 0.2])
def test_deadman_stops_wheels_after_commands_stop(emulator, config, h, deadman_s):
    """Zero goes out deadman_s after the last command; the node's ramp brings the wheels to rest within
    ~30 ms more. With deadman_s = 0.1 the wheels are at rest well within 200 ms of the last command."""
    b = h.make_base(config, deadman_s=deadman_s)
    b.connect()
    b.lifecycle.state = "connected"
    try:
        b.enable()
        b.lifecycle.state = "enabled"
        hold_velocity(b, {"m1": 3.0, "m2": 3.0}, 0.15)
        assert b.odometry().velocities["m1"] == pytest.approx(3.0, rel=0.02)
        last = h.clock.now()
        b.set_velocity({"m1": 3.0, "m2": 3.0})
        stopped = h.wait_until(lambda: all(abs(v) < 0.02 for v in b.odometry().velocities.values()), 1.0)
        assert stopped is not None, "wheels still turning 1 s after the last command"
        zeros = [t for t, v in emulator.node(h.LEFT).input_log if t > last and v == 0.0]
        zero_after = zeros[0] - last
        print(f"\ndeadman {deadman_s:.2f} s: zero received by node {zero_after * 1000:.0f} ms, "
              f"wheels at rest {stopped * 1000:.0f} ms after the last command")
        # The first supervisor cycle after deadman_s sends zero; the node reads it on its next tick.
        assert deadman_s <= zero_after <= deadman_s + config.supervisor_period_s + 0.002 + 1e-9
        assert stopped <= deadman_s + 0.06
        assert b.counters.deadman_stops == 1
        assert emulator.node(h.LEFT).watchdog_expiries == 0  # the host stopped it, not the node
    finally:
        b.close()


@contextlib.contextmanager
def enabled_base(base):
    """``base`` connected and enabled as its Robot would, closed on the way out."""
    base.connect()
    base.lifecycle.state = "connected"
    try:
        base.enable()
        base.lifecycle.state = "enabled"
        yield base
    finally:
        base.close()


def test_keepalive_feeds_a_tight_node_watchdog(channel, config, h):
    """Node watchdog 0.1 s, shorter than the deadman: the host repeats its setpoint, so neither idling
    while enabled nor a caller commanding every 0.15 s trips it; the deadman still ends motion."""
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD,
                        watchdog_timeout=0.1, clock=h.clock) as emu, enabled_base(h.make_base(config)) as b:
        h.clock.sleep(0.3)  # enabled, no commands from the caller
        for _ in range(3):
            b.set_velocity({"m1": 1.0, "m2": 1.0})
            h.clock.sleep(0.15)
        assert b.odometry().velocities["m1"] == pytest.approx(1.0, rel=0.02)
        assert emu.node(h.LEFT).watchdog_expiries == 0 and emu.node(h.RIGHT).watchdog_expiries == 0
        assert emu.node(h.LEFT).axis_state == AxisState.CLOSED_LOOP_CONTROL
        h.clock.sleep(0.25)
        assert b.counters.deadman_stops == 1 and emu.node(h.LEFT).input_vel == 0.0


def test_a_busy_host_changes_nothing_on_the_host_clock(channel, config, h):
    """Wall time the host spends computing is no emulated time: a node watchdog of 0.1 s, heartbeat
    timeout 0.2 s and the deadman all hold across 0.3 s of wall time between two commands."""
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD,
                        watchdog_timeout=0.1, clock=h.clock) as emu, enabled_base(h.make_base(config)) as b:
        b.set_velocity({"m1": 1.0, "m2": 1.0})
        h.clock.sleep(0.1)
        time.sleep(0.3)  # the host is busy (wall time): the robot's time stands still
        b.set_velocity({"m1": 1.0, "m2": 1.0})
        h.clock.sleep(0.1)
        assert b.fault is None and b.counters.deadman_stops == 0
        assert emu.node(h.LEFT).watchdog_expiries == 0
        assert b.odometry().velocities["m1"] == pytest.approx(1.0, rel=0.02)


def test_the_same_commands_give_the_same_run(config, h):
    """Host clock: what the nodes received and what the driver read repeat exactly, run after run."""
    def run() -> tuple:
        clock, channel = HostClock(), f"devlearn-test-{uuid.uuid4().hex[:8]}"
        cfg = build(CanConfig, h.can_table(channel), source="test.toml", key="can")
        with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD, clock=clock) as emu:
            with enabled_base(h.make_base_on(cfg, clock)) as b:
                result = b.drive({"m1": 1.0, "m2": -0.5}, timeout=3.0)
                clock.sleep(0.3)  # past the deadman
                odo = b.odometry()
            return emu.node(h.LEFT).input_log, emu.node(h.RIGHT).input_log, result.positions, odo

    first = run()
    assert len(first[0]) > 10
    assert run() == first


def test_silent_node_is_a_fault_naming_it_and_stops_the_wheels(enabled, emulator, h):
    hold_velocity(enabled, {"m1": 2.0, "m2": 2.0}, 0.1)
    emulator.set_silent(h.RIGHT)
    silenced = h.clock.now()
    with pytest.raises(DeviceFaultError) as info:
        hold_velocity(enabled, {"m1": 2.0, "m2": 2.0}, 1.0)
    latency = h.clock.now() - silenced
    assert info.value.device == f"ODrive node {h.RIGHT} (m2)"
    assert "silent: no heartbeat" in info.value.detail and "check its power" in info.value.detail
    # heartbeat_timeout_s 0.2, heartbeats every 50 ms
    assert 0.2 - h.HEARTBEAT_PERIOD <= latency < 0.2 + 2 * h.HEARTBEAT_PERIOD
    # The node still on the bus was commanded to zero (the frame is in flight for a moment) and stopped.
    assert h.wait_until(lambda: emulator.node(h.LEFT).input_vel == 0.0, 0.05) is not None
    assert h.wait_until(lambda: abs(emulator.node(h.LEFT).vel) < 1e-6, 0.2) is not None
    # The fault is latched: more motion refused, odometry refused, stop() still allowed.
    with pytest.raises(DeviceFaultError, match=f"node {h.RIGHT}"):
        enabled.set_velocity({"m1": 0.5})
    with pytest.raises(DeviceFaultError):
        enabled.odometry()
    enabled.stop()
    assert enabled.fault is not None and enabled.fault.device.endswith("(m2)")


def test_axis_error_is_a_fault_naming_node_and_error(enabled, emulator, h):
    hold_velocity(enabled, {"m1": 2.0, "m2": 2.0}, 0.1)
    emulator.inject_axis_error(h.LEFT)
    with pytest.raises(DeviceFaultError) as info:
        hold_velocity(enabled, {"m1": 2.0, "m2": 2.0}, 1.0)
    assert info.value.device == f"ODrive node {h.LEFT} (m1)"
    assert "CONTROLLER_FAILED" in info.value.detail
    assert h.wait_until(lambda: emulator.node(h.RIGHT).input_vel == 0.0, 0.05) is not None
    # enable() refuses while the fault is latched; a reconnect clears errors and recovers.
    with pytest.raises(DeviceFaultError):
        enabled.enable()
    enabled.close()
    enabled.connect()
    enabled.enable()
    assert enabled.fault is None
    assert emulator.node(h.LEFT).axis_state == AxisState.CLOSED_LOOP_CONTROL


@pytest.mark.parametrize("timing", ["host", "wall"])
def test_close_is_idempotent_and_leaves_no_threads(channel, config, h, timing):
    """On the wall: the emulator, a Notifier and the supervisor are threads. On the host clock: none."""
    baseline = set(threading.enumerate())
    wall = timing == "wall"
    emu = OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD,
                         clock=None if wall else h.clock).start()
    b = h.make_wall_base(config) if wall else h.make_base(config)
    b.connect()
    b.enable()
    b.lifecycle.state = "enabled"
    b.set_velocity({"m1": 1.0, "m2": 1.0})
    threads = len(set(threading.enumerate()) - baseline)
    assert threads >= 3 if wall else threads == 0
    b.close()
    # The nodes take the frames in on their next tick (wall: their thread's; host: the clock's).
    assert h.wait_until_on(lambda: h.nodes_idle(emu), 1.0, clock=None if wall else h.clock) is not None
    b.close()
    emu.stop()
    emu.stop()
    assert set(threading.enumerate()) <= baseline
    b.lifecycle.state = "connected"
    b.stop()  # zero to a closed bus: a no-op, not an error
    with pytest.raises(HalConnectionError, match="bus not open"):
        b.odometry()


def test_command_to_encoder_latency(channel, h):
    """Passthrough input: how long from set_velocity until the odometry reports the new speed."""
    config = build(CanConfig, h.can_table(channel, input_mode="passthrough"), source="test.toml", key="can")
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD, clock=h.clock) as emu:
        b = h.make_base(config)
        b.connect()
        b.lifecycle.state = "connected"
        try:
            assert emu.node(h.LEFT).input_mode == InputMode.PASSTHROUGH
            b.enable()
            b.lifecycle.state = "enabled"
            latencies = []
            for w in (1.0, -1.0, 2.0, 0.0, 1.5):
                b.set_velocity({"m1": w, "m2": w})
                def shows(w=w):
                    return all(abs(v - w) < 1e-3 for v in b.odometry().velocities.values())
                seen = h.wait_until(shows, 0.2, period=0.001)
                assert seen is not None, f"odometry never showed {w} rad/s"
                latencies.append(seen)
                h.clock.sleep(0.0237)  # not a multiple of the encoder period: sample every phase
            print(f"\ncommand -> encoder estimate: mean {1000 * sum(latencies) / len(latencies):.1f} ms, "
                  f"max {1000 * max(latencies):.1f} ms (encoder period 10 ms)")
            assert max(latencies) < 0.05
        finally:
            b.close()


def test_emulator_watchdog_zeroes_input_velocity(channel, clock):
    with OdriveEmulator(channel, (2,), watchdog_timeout=0.1, ramp_rate=100.0, clock=clock) as emu, \
            can.Bus(interface="virtual", channel=channel) as bus:
        bus.send(odrive.set_axis_state(2, AxisState.CLOSED_LOOP_CONTROL))
        bus.send(can.Message(arbitration_id=odrive.arbitration_id(2, odrive.Cmd.SET_INPUT_VEL), data=b"\x01",
                             is_extended_id=False))  # malformed: ignored, the node lives on
        bus.send(odrive.set_input_vel(2, 1.0))
        clock.sleep(0.05)
        assert emu.node(2).input_vel == 1.0 and emu.node(2).vel > 0
        clock.sleep(0.15)
        snap = emu.node(2)
        assert snap.input_vel == 0.0 and snap.watchdog_expiries == 1
        assert snap.axis_state == AxisState.CLOSED_LOOP_CONTROL
        # E-stop latches an error and idles; an armed request is refused until Clear_Errors.
        bus.send(odrive.estop(2))
        bus.send(odrive.set_axis_state(2, AxisState.CLOSED_LOOP_CONTROL))
        clock.sleep(0.02)
        assert emu.node(2).axis_error == odrive.ESTOP_REQUESTED and emu.node(2).axis_state == AxisState.IDLE
        bus.send(odrive.clear_errors(2))
        bus.send(odrive.set_axis_state(2, AxisState.CLOSED_LOOP_CONTROL))
        clock.sleep(0.02)
        assert emu.node(2).axis_error == 0 and emu.node(2).axis_state == AxisState.CLOSED_LOOP_CONTROL
        bus.send(odrive.reboot(2))
        clock.sleep(0.02)
        assert emu.node(2).axis_state == AxisState.IDLE and emu.node(2).pos == 0.0
        # Cyclic messages: heartbeat at 10 Hz, encoder estimates at 100 Hz.
        counts = {odrive.Cmd.HEARTBEAT: 0, odrive.Cmd.GET_ENCODER_ESTIMATES: 0}
        while bus.recv(timeout=0) is not None:  # drop what queued up while we were not reading
            pass
        clock.sleep(0.3)
        while (msg := bus.recv(timeout=0)) is not None:
            if odrive.split_id(msg.arbitration_id)[1] in counts:
                counts[odrive.split_id(msg.arbitration_id)[1]] += 1
        assert 2 <= counts[odrive.Cmd.HEARTBEAT] <= 4
        assert 29 <= counts[odrive.Cmd.GET_ENCODER_ESTIMATES] <= 31
    assert emu.error is None


def test_send_failure_is_a_connection_error_naming_bus_and_node(enabled, monkeypatch, h):
    def refuse(msg, timeout=None):
        raise can.CanOperationError("Transmit buffer full")

    monkeypatch.setattr(enabled._bus, "send", refuse)
    with pytest.raises(HalConnectionError) as info:
        enabled.set_velocity({"m1": 1.0, "m2": 1.0})
    expected = f"sending SET_INPUT_VEL to ODrive node {h.LEFT} (m1) failed (Transmit buffer full)"
    assert expected in str(info.value)
    assert isinstance(info.value.__cause__, can.CanOperationError)


def test_receive_failure_is_a_fault_naming_the_bus(enabled, emulator, monkeypatch, channel, h):
    hold_velocity(enabled, {"m1": 1.0, "m2": 1.0}, 0.05)

    def broken(timeout=None):
        raise can.CanOperationError("bus off")

    monkeypatch.setattr(enabled._bus, "recv", broken)
    with pytest.raises(DeviceFaultError) as info:
        hold_velocity(enabled, {"m1": 1.0, "m2": 1.0}, 0.5)
    assert info.value.device == f"CAN {channel} (virtual)" and "bus off" in info.value.detail
    assert h.wait_until(lambda: emulator.node(h.LEFT).input_vel == 0.0, 0.05) is not None
