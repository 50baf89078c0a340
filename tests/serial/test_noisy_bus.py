"""The servo bus on a noisy line: a sync read keeps the replies that came and reads only the missing
servos again, and a reply the other end has finished sending is given up without the allowance."""

from __future__ import annotations

import time

import dynamixel_sdk as sdk
import pytest

from backends.emulated.dynamixel import DxlBusEmulator, Faults, ServoSpec
from backends.serial.dynamixel import bus as bus_module
from backends.serial.dynamixel.bus import REPLIES_DONE_QUIET_S, ServoBus, port_class
from robot_hal import SafetyCounters

XL = 1060
IDS = (1, 2, 3, 4, 5, 6)
PRESENT_POSITION = (132, 4)


@pytest.fixture(autouse=True)
def sdk_reply_window(monkeypatch):
    """A loaded machine may delay the emulator's thread beyond the SDK's 2 x 16 ms (see test_dxl_emulator)."""
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)


def test_a_sync_read_on_a_noisy_bus_reads_again_only_the_servos_still_missing(monkeypatch):
    # 15 % of status packets with a flipped bit: a read of all six fails in 62 % of the tries, so
    # retrying the whole chain (7 tries) loses one read in 30 (88 % of these 60-read runs fail);
    # a retry per missing servo loses one in 600,000.
    servos = [ServoSpec(i, XL, position=1000 + 10 * i) for i in IDS]
    asked: list[tuple[int, ...]] = []
    real = sdk.GroupSyncRead

    class Recording(real):
        def txPacket(self):  # noqa: N802 - the SDK's name
            asked.append(tuple(self.data_dict))
            return super().txPacket()

    monkeypatch.setattr(bus_module.dynamixel(), "GroupSyncRead", Recording)
    counters = SafetyCounters()
    with DxlBusEmulator(servos, faults=Faults(corrupt_packet_rate=0.15, seed=3)) as emu:
        bus = ServoBus(emu.port, 1_000_000, {i: f"j{i}" for i in IDS}, counters, retries=6)
        bus.open()
        try:
            for _ in range(60):
                replies = bus.sync_read(IDS, *PRESENT_POSITION)
                assert sorted(replies) == list(IDS)
                assert {i: int.from_bytes(d, "little") for i, (d, _) in replies.items()} == \
                    {i: 1000 + 10 * i for i in IDS}
        finally:
            bus.close()
    assert counters.retries > 10
    retried = [ids for ids in asked if ids != IDS]
    assert retried, "no retry asked for fewer servos than the whole chain"
    assert all(set(ids) < set(IDS) for ids in retried)
    assert len(asked) == 60 + counters.retries


def test_a_reply_the_other_end_has_finished_is_given_up_after_a_short_quiet_time():
    port = port_class()("/dev/null")
    port.reply_allowance_ms = 60_000.0  # what a busy host's wall clock would need
    port.getBytesAvailable = lambda: 0
    done = [False]
    port.replies_done = lambda: done[0]
    port.setPacketTimeout(10)
    time.sleep(2 * REPLIES_DONE_QUIET_S)
    assert not port.isPacketTimeout(), "the other end has not answered everything yet: keep waiting"
    done[0] = True
    assert not port.isPacketTimeout(), "the quiet time starts now"
    time.sleep(1.5 * REPLIES_DONE_QUIET_S)
    assert port.isPacketTimeout()
    # A new packet starts the wait again; without the hook only the allowance ends it.
    port.setPacketTimeout(10)
    port.replies_done = None
    time.sleep(1.5 * REPLIES_DONE_QUIET_S)
    assert not port.isPacketTimeout()


def test_a_present_position_far_outside_the_limits_is_a_corrupt_reply_read_again():
    """1 in 65,536 bad status packets passes its CRC; a position no servo in position mode can be at
    (a soak's wrist read -1.5 million rad) is taken for one, counted and read again."""
    from backends.emulated import EmulatedRobot

    robot = EmulatedRobot.from_config()
    robot.connect()
    try:
        real = robot.bus.sync_read
        bad = [1]

        def corrupting(ids, address, length):
            replies = real(ids, address, length)
            if bad:
                bad.pop()
                data, error = replies[1]
                replies[1] = (data[:6] + (-1_023_409_376).to_bytes(4, "little", signed=True), error)
            return replies

        robot.bus.sync_read = corrupting
        robot.chain._cache = None
        before = robot.counters.retries
        shoulder = robot.arm.read()["shoulder"]
        assert not bad and robot.counters.retries == before + 1
        assert abs(shoulder - robot.arm.specs["shoulder"].home) < 0.05
    finally:
        robot.close()
