"""``devlearn setup-motors``: give new servos (all id 1 at 57600 bit/s out of the box) the ids and the
bus baud rate of a robot.toml, one servo on the line at a time, then ping the whole chain.

The bus work is the backend's (``robot_class(backend).motor_setup()``); this module is the
conversation: each prompt is answered with Enter on stdin, so a script can answer them too (on
``--backend emulated`` the emulated servos are connected as the prompts ask). Torque stays off.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from devlearn.errors import UsageError
from robot_hal import ConfigError, robot_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="robot TOML naming each servo's id and the bus baud rate (default for --backend "
                             "emulated: config/emulated.toml)")
    parser.add_argument("--backend", default="serial", choices=("serial", "emulated"),
                        help="serial (the real robot) or emulated (default: serial)")
    parser.add_argument("--port", default=None, help="serial device of the adapter instead of the config's port")
    parser.add_argument("--joints", default=None, metavar="LIST",
                        help="comma-separated servos (or ODrive wheels) to set up (default: every one of the config, "
                             "in its order)")
    parser.set_defaults(func=run)


def ask(text: str) -> None:
    """Print a prompt and wait for Enter on stdin."""
    print(f"{text}, then press Enter ", end="", flush=True)
    if not sys.stdin.readline():
        print()
        raise UsageError(f"setup-motors: input ended at {text!r}; run it on a terminal (or script every answer)")
    print()


def chosen_joints(text: str | None, joints: tuple[str, ...]) -> tuple[str, ...]:
    if text is None:
        return joints
    wanted = tuple(j.strip() for j in text.split(",") if j.strip())
    unknown = [j for j in wanted if j not in joints]
    if unknown or not wanted:
        raise UsageError(f"--joints: {unknown[0] if unknown else repr(text)}: not a servo of the config "
                         f"(servos: {', '.join(joints)})")
    return wanted


def run(args: argparse.Namespace) -> int:
    tool = robot_class(args.backend).motor_setup()
    if args.config is not None and not args.config.is_file():
        raise ConfigError(f"--config {args.config}: no such file")
    with tool.session(args.config, port=args.port) as session:
        joints = chosen_joints(args.joints, session.joints + session.nodes)
        nodes = tuple(j for j in joints if j in session.nodes)
        joints = tuple(j for j in joints if j not in session.nodes)
        wiring = tool.wiring(session, ask)
        rate = session.config.baud_rate
        print(f"setting up {len(joints)} servo(s) on {session.bus.port_name}: each gets its id from "
              f"{session.source} and the bus rate {rate} bit/s")
        for joint in joints:
            want = session.config.servos[joint].id
            wiring.connect(joint, f"connect only the {joint} servo to the adapter (power on; it becomes id {want})")
            found = session.find(joint)
            print(f"  {joint}: found {found}")
            done = session.assign(joint, found)
            print(f"  {joint}: now {done} (read back)")
        for wheel in nodes:  # ODrive wheels: their node ids on CAN
            want = session.can_config.motors[wheel].node_id
            wiring.connect(wheel, f"connect only the {wheel} ODrive to the CAN bus (power on; it becomes node {want})")
            found = session.find_node(wheel)
            print(f"  {wheel}: found ODrive node {found}")
            print(f"  {wheel}: now ODrive node {session.assign_node(wheel, found)} (saved, heard after a reboot)")
        everything = "every servo, daisy-chained" + (", and every ODrive on CAN" if session.nodes else "")
        wiring.connect(None, f"now connect the whole chain ({everything}) to the adapter")
        report = session.check_chain()
    for joint, (dxl_id, model) in report.expected.items():
        got = report.models[joint]
        status = "ok" if got == model else ("no answer" if got is None else f"answers as model {got}, not {model}")
        print(f"  {joint:<8} id {dxl_id:<3} {status}")
    for dxl_id, model in report.strangers.items():
        print(f"  servo id {dxl_id} (model {model}) answers but is not in the config: set it up alone")
    for wheel, (node_id, heard) in report.nodes.items():
        print(f"  {wheel:<8} ODrive node {node_id:<3} {'ok' if heard else 'no heartbeat'}")
    for node_id in report.stray_nodes:
        print(f"  ODrive node {node_id} is heard but is not in [can.motors]: set it up alone")
    print(f"chain at {report.rate} bit/s: " + ("all answer" if report.ok else "problems found"))
    return 0 if report.ok else 1
