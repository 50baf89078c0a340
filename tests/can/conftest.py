"""Fixtures: emulated ODrive nodes on a private virtual CAN channel, and the real driver on it."""

from __future__ import annotations

import threading
import time
import uuid
from types import SimpleNamespace

import pytest

import robot_hal
from backends.can import CanConfig, OdriveWheelBase
from backends.odrive_emulator import OdriveEmulator
from robot_hal.configfile import build

LEFT, RIGHT = 3, 7  # deliberately not the defaults, so the config is really read
GEAR = 3.0
HEARTBEAT_PERIOD = 0.05


def can_table(channel: str, **overrides) -> dict:
    """A ``[can]`` table as the serial robot's TOML would hold it."""
    table = {
        "interface": "virtual", "channel": channel, "bitrate": 250000, "gear_ratio": GEAR,
        "heartbeat_timeout_s": 0.2, "connect_timeout_s": 0.4, "state_timeout_s": 0.4,
        "motors": {"m1": {"node_id": LEFT, "direction": 1}, "m2": {"node_id": RIGHT, "direction": -1}},
    }
    table.update(overrides)
    return table


def wheel_specs() -> list[robot_hal.JointSpec]:
    return [robot_hal.JointSpec(n, -10.0, 10.0, max_step=12.0, max_velocity=4.0) for n in robot_hal.WHEELS]


def make_base(config: CanConfig, deadman_s: float = 0.2) -> OdriveWheelBase:
    clock, lifecycle, counters = robot_hal.WallClock(), robot_hal.Lifecycle(), robot_hal.SafetyCounters()
    return OdriveWheelBase(config, wheel_specs(), clock, lifecycle, counters, deadman_s=deadman_s)


def wait_until(predicate, timeout: float, period: float = 0.005) -> float | None:
    """Seconds until ``predicate()`` held, or None after ``timeout``."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(period)
    return None


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """Every test leaves no emulator, Notifier or supervisor thread behind."""
    before = set(threading.enumerate())
    yield
    leaked = lambda: set(threading.enumerate()) - before  # noqa: E731
    wait_until(lambda: not leaked(), 1.0)
    assert not leaked(), f"threads left running: {sorted(t.name for t in leaked())}"


@pytest.fixture
def h():
    """Helpers and constants for the test modules (importlib import mode: they cannot import conftest)."""
    return SimpleNamespace(LEFT=LEFT, RIGHT=RIGHT, GEAR=GEAR, HEARTBEAT_PERIOD=HEARTBEAT_PERIOD,
                           can_table=can_table, make_base=make_base, wait_until=wait_until)


@pytest.fixture
def channel() -> str:
    return f"devlearn-test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def emulator(channel):
    emu = OdriveEmulator(channel, (LEFT, RIGHT), heartbeat_period=HEARTBEAT_PERIOD, encoder_period=0.01,
                         ramp_rate=100.0, watchdog_timeout=0.5)
    with emu:
        yield emu
    assert emu.error is None, f"emulator thread failed: {emu.error!r}"


@pytest.fixture
def config(channel) -> CanConfig:
    return build(CanConfig, can_table(channel), source="test.toml", key="can")


@pytest.fixture
def base(emulator, config):
    """A connected wheel base (lifecycle set as the robot would after its own connect)."""
    b = make_base(config)
    b.connect()
    b.lifecycle.state = "connected"
    yield b
    b.close()


@pytest.fixture
def enabled(base):
    base.enable()
    base.lifecycle.state = "enabled"
    return base
