"""Fixtures: emulated ODrive nodes on a private virtual CAN channel, and the real driver on it.

Both run on one host-driven clock (``HostClock``, as in the emulated robot): time passes only when a
test sleeps on it, so a loaded machine makes these tests slower, never failed. ``wall_base`` and
``robot_hal.WallClock`` keep the real robot's threaded timing under test too."""

from __future__ import annotations

import threading
import uuid
from types import SimpleNamespace

import pytest

import robot_hal
from backends.emulated.clock import HostClock
from backends.emulated.odrive import OdriveEmulator
from backends.serial.odrive import CanConfig, OdriveWheelBase
from backends.serial.odrive.protocol import AxisState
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


def make_base(config: CanConfig, clock, deadman_s: float = 0.2) -> OdriveWheelBase:
    lifecycle, counters = robot_hal.Lifecycle(), robot_hal.SafetyCounters()
    return OdriveWheelBase(config, wheel_specs(), clock, lifecycle, counters, deadman_s=deadman_s)


def wait_until(predicate, timeout: float, period: float = 0.005, clock=None) -> float | None:
    """Seconds on ``clock`` (default: the wall) until ``predicate()`` held, or None after ``timeout``."""
    clock = clock or robot_hal.WallClock()
    start = clock.now()
    while clock.now() - start < timeout:
        if predicate():
            return clock.now() - start
        clock.sleep(period)
    return None


def nodes_idle(emu: OdriveEmulator) -> bool:
    """Both emulated nodes idle with no velocity input: what a closed driver leaves behind."""
    return all(emu.node(n).axis_state == AxisState.IDLE and emu.node(n).input_vel == 0.0 for n in (LEFT, RIGHT))


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """Every test leaves no emulator, Notifier or supervisor thread behind."""
    before = set(threading.enumerate())
    yield
    leaked = lambda: set(threading.enumerate()) - before  # noqa: E731
    wait_until(lambda: not leaked(), 1.0)
    assert not leaked(), f"threads left running: {sorted(t.name for t in leaked())}"


@pytest.fixture
def clock() -> HostClock:
    return HostClock()


@pytest.fixture
def h(clock):
    """Helpers and constants for the test modules (importlib import mode: they cannot import conftest).
    ``make_base`` and ``wait_until`` are on the test's host clock; ``make_wall_base`` on the wall."""
    return SimpleNamespace(
        LEFT=LEFT, RIGHT=RIGHT, GEAR=GEAR, HEARTBEAT_PERIOD=HEARTBEAT_PERIOD, can_table=can_table, clock=clock,
        make_base=lambda config, deadman_s=0.2: make_base(config, clock, deadman_s),
        make_wall_base=lambda config: make_base(config, robot_hal.WallClock()), make_base_on=make_base,
        wait_until=lambda predicate, timeout, period=0.005: wait_until(predicate, timeout, period, clock),
        wait_until_on=wait_until, nodes_idle=nodes_idle)


@pytest.fixture
def channel() -> str:
    return f"devlearn-test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def emulator(channel, clock):
    emu = OdriveEmulator(channel, (LEFT, RIGHT), heartbeat_period=HEARTBEAT_PERIOD, encoder_period=0.01,
                         ramp_rate=100.0, watchdog_timeout=0.5, clock=clock)
    with emu:
        yield emu
    assert emu.error is None, f"emulator thread failed: {emu.error!r}"


@pytest.fixture
def config(channel) -> CanConfig:
    return build(CanConfig, can_table(channel), source="test.toml", key="can")


@pytest.fixture
def base(emulator, config, clock):
    """A connected wheel base (lifecycle set as the robot would after its own connect)."""
    b = make_base(config, clock)
    b.connect()
    b.lifecycle.state = "connected"
    yield b
    b.close()


@pytest.fixture
def enabled(base):
    base.enable()
    base.lifecycle.state = "enabled"
    return base
