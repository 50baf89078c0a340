"""Setting an ODrive's node id over CAN Simple (Set_Axis_Node_ID, then Reboot with its save action),
against the emulated nodes: the frames, the emulator's behaviour, and the setup steps."""

from __future__ import annotations

import itertools

import can
import pytest

from backends.emulated.odrive import OdriveEmulator
from backends.serial.odrive import protocol as odrive
from backends.serial.odrive import setup
from robot_hal import HalConnectionError

REBOOT_S = 0.4  # the emulated node restarts at once
channels = itertools.count()


def test_the_frames():
    frame = odrive.set_axis_node_id(0, 5)
    assert (frame.arbitration_id, bytes(frame.data)) == (0x006, b"\x05\x00\x00\x00")
    assert odrive.decode_node_id(frame.data) == 5
    save = odrive.save_configuration(5)
    assert (save.arbitration_id, bytes(save.data)) == (5 << 5 | 0x016, b"\x01")
    assert odrive.decode_reboot_action(save.data) == odrive.RebootAction.SAVE_CONFIGURATION
    assert odrive.decode_reboot_action(odrive.reboot(5).data) == odrive.RebootAction.REBOOT  # firmware 0.5's
    with pytest.raises(ValueError, match="outside 0..63"):
        odrive.set_axis_node_id(0, 64)


@pytest.fixture
def on_bus():
    """Emulated nodes on a fresh virtual channel, and the host's end of it."""
    made = []

    def make(node_ids):
        channel = f"node-setup-{next(channels)}"
        emu = OdriveEmulator(channel, node_ids).start()
        bus = can.Bus(interface="virtual", channel=channel)
        made.append((emu, bus))
        return emu, bus

    yield make
    for emu, bus in made:
        bus.shutdown()
        emu.stop()


def test_a_new_node_id_is_set_saved_and_survives_a_reboot(on_bus):
    emu, bus = on_bus([0])
    assert setup.find_single_node(bus, "m2") == 0
    setup.assign_node(bus, 0, 7, "m2", reboot_s=REBOOT_S)
    assert emu.node_ids == (7,)
    bus.send(odrive.reboot(7))
    assert set(setup.heard_nodes(bus, REBOOT_S)) == {7}


def test_an_id_set_but_not_saved_is_lost_at_reboot(on_bus):
    emu, bus = on_bus([0])
    bus.send(odrive.set_axis_node_id(0, 7))
    assert 7 in setup.heard_nodes(bus)
    bus.send(odrive.reboot(7))  # firmware 0.5's reboot: nothing saved
    assert set(setup.heard_nodes(bus, REBOOT_S)) == {0}


def test_two_nodes_on_the_bus_are_refused(on_bus):
    _, bus = on_bus([0, 1])
    with pytest.raises(HalConnectionError, match="2 ODrive nodes heard .ids 0, 1.; connect only one"):
        setup.find_single_node(bus, "m1")


def test_a_silent_bus_says_what_to_check(on_bus):
    emu, bus = on_bus([0])
    emu.set_silent(0)
    with pytest.raises(HalConnectionError, match="no ODrive heartbeat"):
        setup.find_single_node(bus, "m1")
