"""``devlearn doctor``: what is on the servo bus of a physical robot (``--config robot.toml``), or of the
emulated one (``--backend emulated``), and what to do about problems."""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from devlearn.app.options import add_robot_arguments
from robot_hal import robot_class


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_robot_arguments(parser, default_backend="serial")
    parser.add_argument("--port", default=None, help="serial device to examine instead of the config's port")
    parser.add_argument(
        "--no-baud-scan", action="store_true", help="do not look for missing servos at other baud rates"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # The backend's own doctor, through its registry entry (a backend without a bus refuses: exit 2).
    report = robot_class(args.backend).diagnose(args.config, port=args.port, scan_bauds=not args.no_baud_scan)
    console = Console()

    ports = Table(title="serial ports")
    for col in ("device", "description", "hardware id", "latency timer"):
        ports.add_column(col)
    for p in report.ports:
        ports.add_row(
            p.device, p.description, p.hwid, "-" if p.latency_timer_ms is None else f"{p.latency_timer_ms} ms"
        )
    if not report.ports:
        ports.add_row("(none found)", "", "", "")
    console.print(ports)

    where = f"{report.port} at {report.baud_rate} bit/s" + (" (emulated)" if report.emulated else "")
    servos = Table(title=f"servos on {where} ({report.config})")
    for col in ("joint", "id", "model", "firmware", "voltage", "temp", "hardware error", "status"):
        servos.add_column(col)
    for s in report.servos:
        status = "[green]ok[/]" if s.found and not s.problem else f"[red]{s.problem}[/]"
        servos.add_row(
            s.joint,
            str(s.id),
            s.model_name if s.found else f"({s.expected_model})",
            "-" if s.firmware is None else str(s.firmware),
            "-" if s.voltage is None else f"{s.voltage:.1f} V",
            "-" if s.temperature is None else f"{s.temperature} C",
            s.hardware_error_meaning,
            status,
        )
    console.print(servos)
    if report.can_checked:
        nodes = Table(title="ODrive nodes on CAN" + (f" ({report.can_error})" if report.can_error else ""))
        for col in ("node", "wheel", "state", "axis error", "heartbeat", "encoder", "status"):
            nodes.add_column(col)
        for n in report.can_nodes:
            encoder = (
                "-" if n.encoder_pos is None else f"{n.encoder_pos:+.3f} turns, {n.encoder_vel:+.3f} turns/s"
            )
            age = "never" if n.heartbeat_age_s is None else f"{n.heartbeat_age_s:.2f} s ago"
            nodes.add_row(
                str(n.node_id),
                n.wheel or "(not in config)",
                n.axis_state_name,
                n.axis_error_text,
                age,
                encoder,
                "[green]ok[/]" if n.ok else "[red]problem[/]",
            )
        console.print(nodes)
    for hint in report.hints:
        console.print(f"[yellow]hint:[/] {hint}")
    found = sum(s.found for s in report.servos)
    console.print(
        f"{found}/{len(report.servos)} servos answer; " + ("bus OK" if report.ok else "problems found")
    )
    return 0 if report.ok else 1
