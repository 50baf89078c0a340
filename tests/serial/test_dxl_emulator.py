"""The servo emulator, as the unmodified dynamixel-sdk sees it through the pty."""

from __future__ import annotations

import os
import time

import dynamixel_sdk as sdk
import pytest

from backends.emulated.dynamixel import DxlBusEmulator, Faults, ServoSpec
from backends.emulated.dynamixel import protocol as p
from backends.serial.dynamixel import tables as ct

XM, XL = 1020, 1060


@pytest.fixture(autouse=True)
def sdk_reply_window(monkeypatch):
    """The SDK waits 2 x 16 ms of wall time for a status packet; the emulator's thread cannot promise
    that on a loaded machine (a round trip failed with 4 CPU-bound processes beside it). These tests
    check bytes and protocol, not timing, so the SDK gets a 2 x 250 ms window."""
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)


def test_crc_and_ping_vector_from_the_manual():
    assert p.encode(1, ct.PING) == bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
    assert p.crc16(bytes.fromhex("FF FF FD 00 01 03 00 01")) == 0x4E19


def test_stuffing_round_trip_and_reader_resyncs_after_garbage():
    params = bytes.fromhex("74 00 FF FF FD 00 FF FF FD FD")
    packet = p.encode(3, ct.WRITE, params)
    body = packet[7:-2]
    assert body.count(b"\xff\xff\xfd\xfd") == 2  # each FF FF FD got its FD
    reader = p.PacketReader()
    reader.feed(b"\x00\xff\x12" + packet[:5])
    assert reader.next_packet() is None
    reader.feed(packet[5:])
    got = reader.next_packet()
    assert (got.dxl_id, got.instruction, got.params) == (3, ct.WRITE, params)
    bad = bytearray(packet)
    bad[-1] ^= 0xFF
    reader.feed(bytes(bad))
    with pytest.raises(p.CrcMismatch):
        reader.next_packet()


@pytest.fixture
def bus():
    servos = [ServoSpec(1, 1030, firmware=38), ServoSpec(2, XM), ServoSpec(3, XL, position=1000)]
    with DxlBusEmulator(servos) as emu:
        port = sdk.PortHandler(emu.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:
            yield emu, port, sdk.PacketHandler(2.0)
        finally:
            port.closePort()


def test_ping_status_packet_is_the_manuals_example(bus):
    emu, port, _ = bus
    fd = os.open(emu.port, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, p.encode(1, ct.PING))
        deadline, got = time.monotonic() + 1.0, b""
        while len(got) < 14 and time.monotonic() < deadline:
            time.sleep(0.002)
            got += os.read(fd, 64)
    finally:
        os.close(fd)
    # e-Manual, protocol 2.0 ping example: XM430-W210 (model 1030), firmware 38.
    assert got == bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")


def test_sdk_ping_read_write_round_trip(bus):
    emu, port, ph = bus
    assert ph.ping(port, 2)[:2] == (XM, sdk.COMM_SUCCESS)
    assert ph.ping(port, 3)[:2] == (XL, sdk.COMM_SUCCESS)
    assert ph.ping(port, 9)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.read4ByteTxRx(port, 3, 132) == (1000, sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 65, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 2, 65) == (1, sdk.COMM_SUCCESS, 0)
    # Writing a read-only address is an access error; so is half of a 4-byte field.
    assert ph.write2ByteTxRx(port, 2, 0, 5) == (sdk.COMM_SUCCESS, ct.ERR_ACCESS)
    assert ph.write2ByteTxRx(port, 2, 117, 5) == (sdk.COMM_SUCCESS, ct.ERR_ACCESS)
    assert emu.stats.crc_errors == 0


def test_stuffing_both_ways_through_the_sdk(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 2, 11, 4) == (sdk.COMM_SUCCESS, 0)  # extended position: any goal
    goal = 0x00FDFFFF  # little-endian FF FF FD 00: stuffed in the instruction and in the status packet
    assert ph.write4ByteTxRx(port, 2, 116, goal) == (sdk.COMM_SUCCESS, 0)
    assert emu.servo(2).get("goal_position") == goal
    assert ph.read4ByteTxRx(port, 2, 116) == (goal, sdk.COMM_SUCCESS, 0)


def test_eeprom_refused_while_torque_on(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 11, 1) == (sdk.COMM_SUCCESS, ct.ERR_ACCESS)
    assert emu.servo(2).mode == 3
    assert ph.write1ByteTxRx(port, 2, 64, 0) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 11, 1) == (sdk.COMM_SUCCESS, 0)
    assert emu.servo(2).mode == 1


def test_sync_write_then_sync_read_follow_the_motion(bus):
    emu, port, ph = bus
    for i in (1, 2):
        ph.write4ByteTxRx(port, i, 112, 100)  # profile velocity 100 x 0.229 rpm = 1563 ticks/s
        ph.write1ByteTxRx(port, i, 64, 1)
    write = sdk.GroupSyncWrite(port, ph, 116, 4)
    write.addParam(1, list((2548).to_bytes(4, "little")))
    write.addParam(2, list((1548).to_bytes(4, "little")))
    start = time.monotonic()
    assert write.txPacket() == sdk.COMM_SUCCESS
    read = sdk.GroupSyncRead(port, ph, 132, 4)
    read.addParam(1)
    read.addParam(2)
    time.sleep(0.1)
    assert read.txRxPacket() == sdk.COMM_SUCCESS
    elapsed = time.monotonic() - start
    moved = read.getData(1, 132, 4) - 2048
    expected = 100 * 0.229 / 60 * 4096 * elapsed
    assert 0.5 * expected <= moved <= 1.1 * expected + 20  # loose: thread scheduling; exact test below
    time.sleep(0.35)
    assert read.txRxPacket() == sdk.COMM_SUCCESS
    assert read.getData(1, 132, 4) == 2548
    assert read.getData(2, 132, 4) == 1548


def test_goal_outside_position_limits_is_refused(bus):
    emu, port, ph = bus
    ph.write4ByteTxRx(port, 2, 48, 3000)
    ph.write1ByteTxRx(port, 2, 64, 1)
    assert ph.write4ByteTxRx(port, 2, 116, 3500) == (sdk.COMM_SUCCESS, ct.ERR_DATA_LIMIT)
    assert emu.servo(2).get("goal_position") == 2048


def test_blocked_gripper_current_rises(bus):
    emu, port, ph = bus
    ph.write1ByteTxRx(port, 2, 64, 1)
    free = ph.read2ByteTxRx(port, 2, 126)[0]
    emu.block(2, 1900)
    ph.write4ByteTxRx(port, 2, 116, 1500)
    time.sleep(0.2)
    position = ph.read4ByteTxRx(port, 2, 132)[0]
    current = ph.read2ByteTxRx(port, 2, 126)[0]
    assert position == 1900
    assert current > 1000 > free + 100  # 400 ticks of error saturate at the 1193 current limit


def test_one_sided_obstacle_lets_the_servo_back_away_and_the_world_sets_its_load(bus):
    emu, port, ph = bus
    ph.write1ByteTxRx(port, 2, 64, 1)
    emu.block(2, 1900, side=-1, load=300)  # a toy below 1900 ticks: closing stops there
    ph.write4ByteTxRx(port, 2, 116, 1500)
    time.sleep(0.2)
    assert ph.read4ByteTxRx(port, 2, 132)[0] == 1900
    current = ph.read2ByteTxRx(port, 2, 126)[0]
    assert current - 65536 == -300  # pushing toward lower ticks, at the load the world imposed
    ph.write4ByteTxRx(port, 2, 116, 2300)  # opening is free
    time.sleep(0.2)
    assert ph.read4ByteTxRx(port, 2, 132)[0] == 2300
    assert abs(ph.read2ByteTxRx(port, 2, 126)[0]) < 100
    # A one-sided obstacle put behind a servo's position puts it back on the obstacle.
    emu.block(2, 2200, side=1)
    assert ph.read4ByteTxRx(port, 2, 132)[0] == 2200


def test_scheduled_unplug_and_scaled_wire_time():
    from backends.emulated.clock import ScaledClock

    clock = ScaledClock(10.0)
    with DxlBusEmulator([ServoSpec(1), ServoSpec(2)], clock=clock.now, time_scale=10.0) as emu:
        emu.unplug_at[2] = clock.now() + 0.5
        port = sdk.PortHandler(emu.port)
        port.openPort()
        port.setBaudRate(1_000_000)
        ph = sdk.PacketHandler(2.0)
        assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS
        time.sleep(0.06)  # 0.6 emulated seconds
        assert ph.ping(port, 2)[1] != sdk.COMM_SUCCESS and ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
        # Wire time is slept scaled down: 1000 pings would take >= 1000 x 0.25 ms on a real 1 Mbit/s bus.
        before, t0 = emu.stats.wire_time_s, time.monotonic()
        for _ in range(200):
            ph.ping(port, 1)
        modelled = emu.stats.wire_time_s - before
        assert modelled > 200 * 24 * 10e-6  # 24 bytes a ping round trip at 10 us a byte
        assert time.monotonic() - t0 >= modelled / 10.0
        port.closePort()


def test_velocity_mode_integrates_and_watchdog_stops_the_wheel(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 3, 11, 1) == (sdk.COMM_SUCCESS, 0)
    ph.write1ByteTxRx(port, 3, 64, 1)
    ph.write1ByteTxRx(port, 3, 98, 5)  # 100 ms
    ph.write4ByteTxRx(port, 3, 104, 200)  # 45.8 rpm = 3127 ticks/s
    time.sleep(0.05)
    velocity, _, _ = ph.read4ByteTxRx(port, 3, 128)
    assert velocity == 200
    time.sleep(0.3)  # silence: the watchdog fires 100 ms after the last packet
    snap = emu.snapshot()[3]
    assert snap["present_velocity"] == 0 and snap["bus_watchdog"] == 0xFF
    travelled = snap["present_position"] - 1000
    # Not before the watchdog's 0.15 s; and well before the 0.35 s of the test, however late a loaded
    # machine schedules the emulator's thread (it once travelled 0.19 s worth beside 6 busy processes).
    assert 0.8 * 3127 * 0.15 < travelled < 3127 * 0.3
    # Goals are refused until the host clears the watchdog.
    assert ph.write4ByteTxRx(port, 3, 104, 100) == (sdk.COMM_SUCCESS, ct.ERR_DATA_RANGE)
    assert ph.write1ByteTxRx(port, 3, 98, 0) == (sdk.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 3, 104, 100) == (sdk.COMM_SUCCESS, 0)


def test_hardware_error_alert_torque_off_and_reboot(bus):
    emu, port, ph = bus
    ph.write1ByteTxRx(port, 2, 64, 1)
    emu.set_hardware_error(2, 0x20)  # overload
    value, result, error = ph.read1ByteTxRx(port, 2, 70)
    assert (value, result, error) == (0x20, sdk.COMM_SUCCESS, ct.ERR_ALERT)
    assert not emu.servo(2).torque_enabled
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, ct.ERR_ALERT)
    assert not emu.servo(2).torque_enabled  # shut down until rebooted
    assert ph.reboot(port, 2) == (sdk.COMM_SUCCESS, ct.ERR_ALERT)
    assert ph.read1ByteTxRx(port, 2, 70) == (0, sdk.COMM_SUCCESS, 0)


def test_unplugged_servo_stops_answering_the_others_do_not(bus):
    emu, port, ph = bus
    emu.unplug(2)
    read = sdk.GroupSyncRead(port, ph, 132, 4)
    for i in (1, 3):
        read.addParam(i)
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert read.txRxPacket() == sdk.COMM_SUCCESS
    emu.plug(2)
    assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS


def test_wrong_baud_rate_gets_no_answer(bus):
    emu, port, ph = bus
    assert port.setBaudRate(57_600)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_wire_time_and_return_delay_are_modelled(bus):
    emu, port, ph = bus
    emu.stats.reset()
    ph.read4ByteTxRx(port, 1, 132)  # 14-byte read, 15-byte status, 250 x 2 us return delay
    assert emu.stats.wire_time_s == pytest.approx(29 * 10 / 1e6 + 500e-6)
    ph.write1ByteTxRx(port, 1, 9, 0)
    emu.stats.reset()
    start = time.perf_counter()
    for _ in range(5):
        ph.read4ByteTxRx(port, 1, 132)
    assert emu.stats.wire_time_s == pytest.approx(5 * 29e-5)
    assert time.perf_counter() - start >= emu.stats.wire_time_s


def test_faults_are_seeded():
    packet = p.status(1, 0, bytes(range(40)))
    runs = []
    for _ in range(2):
        faults = Faults(drop_byte_rate=0.02, corrupt_byte_rate=0.02, corrupt_packet_rate=0.3, seed=7)
        runs.append([faults.apply(packet) for _ in range(50)])
    assert runs[0] == runs[1]
    altered = sum(out != packet for out in runs[0])
    assert 10 < altered < 50
    assert any(len(out) < len(packet) for out in runs[0])  # some bytes dropped
    assert Faults(seed=7).apply(packet) == packet  # no rates, no faults


def test_corrupted_status_packets_are_seen_by_the_sdk():
    with DxlBusEmulator([ServoSpec(1)], sleep=False) as emu:
        emu.faults = Faults(corrupt_packet_rate=0.3, seed=7)
        port = sdk.PortHandler(emu.port)
        port.openPort()
        ph = sdk.PacketHandler(2.0)
        results = [ph.read4ByteTxRx(port, 1, 132)[1] for _ in range(20)]
        port.closePort()
    assert 0 < results.count(sdk.COMM_SUCCESS) < 20
    assert set(results) - {sdk.COMM_SUCCESS} <= {sdk.COMM_RX_CORRUPT, sdk.COMM_RX_TIMEOUT}


def test_motion_runs_on_the_emulators_own_clock():
    """With an injected clock the motion is exact: profile velocity 100 = 1563.1 ticks/s."""
    t = [10.0]
    with DxlBusEmulator([ServoSpec(1)], clock=lambda: t[0], sleep=False) as emu:
        port = sdk.PortHandler(emu.port)
        port.openPort()
        ph = sdk.PacketHandler(2.0)
        ph.write4ByteTxRx(port, 1, 112, 100)
        ph.write1ByteTxRx(port, 1, 64, 1)
        ph.write4ByteTxRx(port, 1, 116, 3000)
        t[0] += 0.2
        assert ph.read4ByteTxRx(port, 1, 132)[0] == 2048 + round(100 * 0.229 / 60 * 4096 * 0.2)
        assert ph.read1ByteTxRx(port, 1, 122)[0] == 1  # moving
        t[0] += 1.0
        assert ph.read4ByteTxRx(port, 1, 132)[0] == 3000
        assert ph.read1ByteTxRx(port, 1, 122)[0] == 0
        port.closePort()


def test_bulk_read_and_status_return_level(bus):
    emu, port, ph = bus
    bulk = sdk.GroupBulkRead(port, ph)
    assert bulk.addParam(1, 132, 4) and bulk.addParam(3, 0, 2)
    assert bulk.txRxPacket() == sdk.COMM_SUCCESS
    assert bulk.getData(1, 132, 4) == 2048 and bulk.getData(3, 0, 2) == XL
    # Level 1: only reads (and pings) are answered; a write then gets no status packet.
    assert ph.write1ByteTxRx(port, 2, 68, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 65, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 2, 65) == (1, sdk.COMM_SUCCESS, 0)


def test_instruction_with_a_bad_crc_gets_a_crc_error_status(bus):
    emu, port, _ = bus
    packet = bytearray(p.encode(2, ct.READ, bytes([132, 0, 4, 0])))
    packet[-1] ^= 0x01
    fd = os.open(emu.port, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, bytes(packet))
        deadline, got = time.monotonic() + 1.0, b""
        while len(got) < 11 and time.monotonic() < deadline:
            time.sleep(0.002)
            got += os.read(fd, 64)
    finally:
        os.close(fd)
    assert got == p.status(2, ct.ERR_CRC)
    assert emu.stats.crc_errors == 1


def test_start_stop_is_clean_and_idempotent():
    import threading

    before = threading.active_count()
    emu = DxlBusEmulator([ServoSpec(1)])
    for _ in range(2):  # a stopped emulator can be started again, on a new pty
        emu.start()
        port = sdk.PortHandler(emu.port)
        port.openPort()
        assert sdk.PacketHandler(2.0).ping(port, 1)[1] == sdk.COMM_SUCCESS
        port.closePort()
        emu.stop()
        emu.stop()
    assert threading.active_count() == before


def test_host_clock_runs_periodic_work_in_time_order_at_its_due_times():
    """What the ODrive emulator and the CAN supervisor rely on: timers run inside sleep() with the
    clock at their due time, and inside now() when a transaction's wire time made them due."""
    from backends.emulated.clock import HostClock

    clock = HostClock()
    calls = []
    slow = clock.every(0.25, lambda t: calls.append(("slow", t, clock.now())))
    clock.every(0.1, lambda t: calls.append(("fast", t, clock.time())))
    clock.sleep(0.5)
    assert [(name, round(t, 9)) for name, t, _ in calls] == [
        ("fast", 0.1), ("fast", 0.2), ("slow", 0.25), ("fast", 0.3), ("fast", 0.4), ("slow", 0.5), ("fast", 0.5)]
    # (a tie goes to the timer set first)
    assert all(seen == t for _, t, seen in calls)  # the clock read the due time, and no timer ran twice
    assert clock.time() == 0.5
    calls.clear()
    slow()  # cancelled
    clock.advance(0.15)  # a transaction's wire time: nothing runs in the emulator's thread
    assert calls == []
    assert clock.now() == pytest.approx(0.65) and [round(t, 9) for _, t, _ in calls] == [0.6]
