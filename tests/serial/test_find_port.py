"""``devlearn find-port``: the ports with their by-id names, the one that vanished, the scripted flow."""

from __future__ import annotations

import io
from types import SimpleNamespace

import pytest

from devlearn.app.cli import main
from devlearn.app.find_port import find_port
from robot_hal import robot_class

ADAPTER = SimpleNamespace(device="/dev/ttyUSB0", description="FT232R USB UART")
OTHER = SimpleNamespace(device="/dev/ttyACM0", description="OpenCR")


class Lister:
    """Ports as pyserial would list them, one list per look (the last repeats)."""

    def __init__(self, *looks):
        self.looks = list(looks)

    def __call__(self):
        return self.looks.pop(0) if len(self.looks) > 1 else self.looks[0]


@pytest.fixture
def by_id(tmp_path):
    """A /dev/serial/by-id of one link, to a stand-in for /dev/ttyUSB0."""
    folder, device = tmp_path / "by-id", tmp_path / "ttyUSB0"
    folder.mkdir()
    device.touch()
    (folder / "usb-FTDI_FT232R_A1B2C3-if00-port0").symlink_to(device)
    return folder, str(device)


def finder(*looks, by_id=None):
    return robot_class("serial").port_finder(Lister(*looks), **({"by_id": by_id} if by_id else {}))


def test_ports_carry_their_by_id_names(by_id):
    folder, device = by_id
    adapter = SimpleNamespace(device=device, description="FT232R")
    ports = finder([OTHER, adapter], by_id=folder).ports()
    assert [p.device for p in ports] == sorted([device, OTHER.device])
    named = next(p for p in ports if p.device == device)
    assert named.by_id == str(folder / "usb-FTDI_FT232R_A1B2C3-if00-port0") and named.name == named.by_id
    assert next(p for p in ports if p.device == OTHER.device).name == OTHER.device


def test_vanished_is_what_before_has_and_after_does_not():
    f = finder([ADAPTER, OTHER])
    before = f.ports()
    assert [p.device for p in f.vanished(before, [p for p in before if p.device != ADAPTER.device])] == [ADAPTER.device]
    assert f.vanished(before, before) == []


def test_the_interactive_flow_names_the_unplugged_adapter():
    lines = []
    answers = io.StringIO("\n")
    assert find_port(finder([ADAPTER, OTHER], [OTHER]), answers.readline, lines.append) == 0
    assert "unplug the servo bus adapter (USB), then press Enter" in lines
    assert lines[-2] == "the adapter is /dev/ttyUSB0"
    assert '[serial] port = "/dev/ttyUSB0"' in lines[-1]


@pytest.mark.parametrize("after, says", [
    ([ADAPTER, OTHER], "no port vanished"),
    ([], "several ports vanished (a hub?): /dev/ttyACM0, /dev/ttyUSB0"),
])
def test_no_port_or_several_vanishing_is_exit_1(after, says):
    lines = []
    assert find_port(finder([ADAPTER, OTHER], after), io.StringIO("\n").readline, lines.append) == 1
    assert lines[-1].startswith(says)


def test_no_port_at_all_says_so_in_one_line():
    lines = []
    assert find_port(finder([]), io.StringIO("").readline, lines.append) == 1
    assert len(lines) == 1 and lines[0].startswith("no serial port found")


def test_input_ending_before_the_unplug_is_one_line_exit_2(monkeypatch, capsys):
    monkeypatch.setattr("serial.tools.list_ports.comports", lambda: [ADAPTER])
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    assert main(["find-port"]) == 2
    err = capsys.readouterr().err.strip()
    assert "input ended before the adapter was unplugged" in err and "\n" not in err


def test_list_is_one_port_a_line(monkeypatch, capsys):
    monkeypatch.setattr("serial.tools.list_ports.comports", lambda: [OTHER, ADAPTER])
    assert main(["find-port", "--list"]) == 0
    assert capsys.readouterr().out == "/dev/ttyACM0\t-\n/dev/ttyUSB0\t-\n"
