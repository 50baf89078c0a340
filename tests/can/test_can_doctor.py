"""probe_nodes: what `devlearn doctor` prints about the CAN nodes, read only (on the wall clock)."""

from __future__ import annotations

import time

import pytest

from backends.emulated.odrive import OdriveEmulator
from backends.serial.odrive import CanConfig, hints, probe_nodes
from backends.serial.odrive.protocol import AxisState
from robot_hal import HalConnectionError
from robot_hal.configfile import build


def test_probe_reports_configured_missing_and_stray_nodes(channel, h):
    config = build(CanConfig, h.can_table(channel), source="test.toml", key="can")
    # Node RIGHT is absent; node 9 answers but is not in the config (a wrong node_id, typically).
    with OdriveEmulator(channel, (h.LEFT, 9), heartbeat_period=h.HEARTBEAT_PERIOD) as emu:
        emu.inject_axis_error(9, 0x800)
        start = time.monotonic()
        statuses = probe_nodes(config, listen_s=0.15)
        assert time.monotonic() - start < 0.4
        assert emu.node(h.LEFT).input_log == ()  # the probe sent nothing
    by_id = {s.node_id: s for s in statuses}
    assert [s.node_id for s in statuses] == [h.LEFT, h.RIGHT, 9]
    left, right, stray = by_id[h.LEFT], by_id[h.RIGHT], by_id[9]
    assert left.ok and left.wheel == "m1" and left.axis_state == AxisState.IDLE and left.axis_error == 0
    assert 0 <= left.heartbeat_age_s < 2 * h.HEARTBEAT_PERIOD
    assert left.encoder_pos == 0.0
    assert not right.heartbeat_seen and right.axis_state is None and right.heartbeat_age_s is None
    assert right.describe() == f"node {h.RIGHT} (m2): no heartbeat"
    assert stray.wheel is None and stray.axis_error == 0x800 and not stray.ok
    assert "not in config" in stray.describe() and "WATCHDOG_TIMER_EXPIRED" in stray.describe()
    assert left.describe().startswith(f"node {h.LEFT} (m1): idle, axis error 0x00000000 (none), heartbeat 0.")
    advice = hints(statuses, config)
    assert any(a.startswith(f"node {h.RIGHT} (m2) is silent") for a in advice)
    assert any("node(s) 9 answer but are not configured" in a for a in advice)
    assert any(a.startswith("node 9: axis error 0x00000800 (WATCHDOG_TIMER_EXPIRED)") for a in advice)
    assert not any(a.startswith(f"node {h.LEFT}") for a in advice)


def test_probe_of_a_healthy_bus_has_no_hints(channel, config, h):
    # The doctor listens on the wall, so the nodes run on it too.
    with OdriveEmulator(channel, (h.LEFT, h.RIGHT), heartbeat_period=h.HEARTBEAT_PERIOD):
        statuses = probe_nodes(config, listen_s=0.12)
    assert [s.ok for s in statuses] == [True, True]
    assert hints(statuses, config) == []


def test_probe_of_a_silent_bus_says_so(channel, config):
    statuses = probe_nodes(config, listen_s=0.05)
    assert not any(s.heartbeat_seen for s in statuses)
    assert hints(statuses, config)[-1].startswith(f"nothing heard on CAN {channel} (virtual)")


def test_bus_that_cannot_open_is_a_connection_error_naming_it():
    config = CanConfig(interface="no-such-interface", channel="can9")
    with pytest.raises(HalConnectionError, match=r"^CAN can9 \(no-such-interface\): cannot open the bus"):
        probe_nodes(config, listen_s=0.01)
