"""``devlearn find-port``: which serial port is the servo bus adapter. Lists the ports (with their
/dev/serial/by-id names), asks for the adapter to be unplugged and names the port that vanished.
``--list`` prints the ports for scripts, one a line: the device, a tab, the by-id name ("-" when none).
The ports are the serial backend's tool (``robot_class("serial").port_finder()``); the prompts are here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from devlearn.errors import UsageError
from robot_hal import robot_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--list", action="store_true",
                        help="print the ports, one a line (device, tab, /dev/serial/by-id name or -), and exit")
    parser.set_defaults(func=run)


def describe(port) -> str:
    extra = f"  ({port.description})" if port.description and port.description != "n/a" else ""
    return f"{port.device}{extra}" + (f"\n    {port.by_id}" if port.by_id else "")


def find_port(finder, read_line: Callable[[], str], say: Callable[[str], None] = print) -> int:
    """The interactive form: 0 once exactly one port vanished when the adapter was unplugged."""
    before = finder.ports()
    if not before:
        say("no serial port found: plug the adapter in (and see `dmesg` for what the kernel made of it)")
        return 1
    say("serial ports now:")
    for port in before:
        say(f"  {describe(port)}")
    say("unplug the servo bus adapter (USB), then press Enter")
    if not read_line():
        raise UsageError("find-port: input ended before the adapter was unplugged; run it on a terminal, or use --list")
    gone = finder.vanished(before, finder.ports())
    if len(gone) == 1:
        port = gone[0]
        say(f"the adapter is {port.device}" + (f" ({port.by_id})" if port.by_id else ""))
        say(f'put it in your robot TOML: [serial] port = "{port.name}"; now plug the adapter back in')
        return 0
    if not gone:
        say("no port vanished: was it the adapter you unplugged, and is it a USB serial adapter?")
    else:
        say("several ports vanished (a hub?): " + ", ".join(p.device for p in gone) + "; unplug only the adapter")
    return 1


def run(args: argparse.Namespace) -> int:
    finder = robot_class("serial").port_finder()
    if args.list:
        for port in finder.ports():
            print(f"{port.device}\t{port.by_id or '-'}")
        return 0
    return find_port(finder, sys.stdin.readline, lambda line: print(line, flush=True))
