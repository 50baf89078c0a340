"""``diagnose(config)``: what is on the servo bus, compared with what the robot config expects.

Read only: it pings and reads, never writes, so it is safe on a robot in any state. Each problem
comes with a hint that says what to do (wrong baud rate, missing or duplicate id, wrong model,
supply, temperature, hardware errors, the USB adapter's 16 ms latency timer, a busy or forbidden port).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk
import serial
from serial.tools import list_ports

from backends.serial.config import SerialConfig
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import BUSY_HINT, _port_problem, lock_port, port_class
from backends.serial.robot import NO_CONFIG, load_config
from robot_hal import ConfigError, HalError

PING_TRIES = 2


@dataclass(frozen=True)
class PortInfo:
    device: str
    description: str
    hwid: str
    latency_timer_ms: int | None = None


@dataclass(frozen=True)
class ServoReport:
    joint: str
    id: int
    expected_model: int
    found: bool
    model: int | None = None
    firmware: int | None = None
    voltage: float | None = None
    temperature: int | None = None
    hardware_error: int | None = None
    problem: str = ""

    @property
    def model_name(self) -> str:
        return ct.model_name(self.model) if self.model is not None else "-"

    @property
    def hardware_error_meaning(self) -> str:
        return ct.hardware_error_meaning(self.hardware_error) if self.hardware_error is not None else "-"


@dataclass
class DoctorReport:
    config: Path
    port: str
    baud_rate: int
    emulated: bool
    ports: list[PortInfo] = field(default_factory=list)
    servos: list[ServoReport] = field(default_factory=list)
    hints: list[str] = field(default_factory=list)
    port_opened: bool = False
    # ODrive wheels (wheels = "odrive"): backends.serial.odrive's NodeStatus per node, or why the bus did not open.
    can_checked: bool = False
    can_nodes: list[Any] = field(default_factory=list)
    can_error: str = ""

    @property
    def ok(self) -> bool:
        servos = (
            self.port_opened and bool(self.servos) and all(s.found and not s.problem for s in self.servos)
        )
        can = not self.can_checked or (
            not self.can_error and bool(self.can_nodes) and all(n.ok for n in self.can_nodes)
        )
        return servos and can


def latency_timers(sysfs: Path = Path("/sys")) -> dict[str, int]:
    """USB-serial adapters' latency timers (ms), by tty name (``ttyUSB0``)."""
    out = {}
    for path in sorted((sysfs / "bus" / "usb-serial" / "devices").glob("*/latency_timer")):
        try:
            out[path.parent.name] = int(path.read_text().strip())
        except (OSError, ValueError):
            continue
    return out


def diagnose(
    config_path: Path | str | None,
    *,
    port: str | None = None,
    sysfs: Path = Path("/sys"),
    scan_bauds: bool = True,
    can_listen_s: float | None = None,
    emulated: bool = False,
) -> DoctorReport:
    """Ping every servo of the config and read its health; ``port`` overrides the file's port
    (``emulated``: it is an emulator's pty, so other adapters' hints are left out).
    With ``wheels = "odrive"`` the CAN nodes of ``[can]`` are listened to as well (``backends.serial.odrive``)."""
    if config_path is None:
        raise ConfigError(NO_CONFIG)
    config_path = Path(config_path)
    loaded = load_config(config_path)
    config = loaded.serial
    report = DoctorReport(config_path, port or config.port, config.baud_rate, emulated)
    timers = latency_timers(sysfs)
    report.ports = [
        PortInfo(p.device, p.description, p.hwid, timers.get(Path(p.device).name))
        for p in list_ports.comports()
    ]
    _check_latency(report, timers)
    _check_bus(report, config, scan_bauds)
    if config.wheels == "odrive":
        _check_can(report, loaded.can_table or {}, config_path, can_listen_s)
    return report


def _check_bus(report: DoctorReport, config: SerialConfig, scan_bauds: bool) -> None:
    handler = port_class()(report.port)
    handler.reply_allowance_ms = 1e3 * config.reply_allowance_s
    handler.baudrate = config.baud_rate
    try:
        handler.openPort()
    except serial.SerialException as e:
        report.hints.append(f"{report.port}: cannot open: {_port_problem(e)}")
        if report.ports:
            report.hints.append("serial ports present: " + ", ".join(p.device for p in report.ports))
        return
    if not lock_port(handler):
        handler.closePort()
        report.hints.append(f"{report.port}: {BUSY_HINT}; stop it first (pinging now would disturb it)")
        return
    report.port_opened = True
    try:
        _check_servos(report, config, handler, scan_bauds)
    finally:
        handler.closePort()


def _check_can(report: DoctorReport, can_table: dict, config_path: Path, listen_s: float | None) -> None:
    """The ODrive nodes, as ``backends.serial.odrive`` hears them (read only: it sends nothing)."""
    from backends.serial import odrive as can_backend
    from robot_hal.configfile import build

    can_config = build(can_backend.CanConfig, can_table, source=str(config_path), key="can")
    report.can_checked = True
    try:
        report.can_nodes = list(can_backend.probe_nodes(can_config, listen_s))
    except HalError as e:
        report.can_error = str(e)
        report.hints.append(f"CAN: {e}")
        return
    report.hints.extend(can_backend.hints(report.can_nodes, can_config))


def _check_latency(report: DoctorReport, timers: dict[str, int]) -> None:
    try:
        name = Path(os.path.realpath(report.port)).name
    except OSError:
        name = Path(report.port).name
    for tty, ms in timers.items():
        if ms <= 1 or (report.emulated and tty != name):
            continue
        which = "" if tty == name else " (if this adapter is the servo bus)"
        report.hints.append(
            f"{tty}: USB latency timer is {ms} ms, so every status packet waits up to {ms} ms{which}; "
            f"set it to 1: echo 1 | sudo tee /sys/bus/usb-serial/devices/{tty}/latency_timer "
            "(or a udev rule)"
        )


def _ping(packets, handler, dxl_id: int) -> tuple[int | None, int]:
    """(model or None, last comm result) after up to PING_TRIES pings."""
    result = sdk.COMM_RX_TIMEOUT
    for _ in range(PING_TRIES):
        model, result, _ = packets.ping(handler, dxl_id)
        if result == sdk.COMM_SUCCESS:
            return model, result
        handler.clearPort()
    return None, result


def _read(packets, handler, dxl_id: int, field: str) -> int | None:
    """A control-table field, or None when no clean answer came in PING_TRIES tries. A failed read
    returns a meaningless value (and may leave a late reply on the line), so its result is checked."""
    f = ct.BY_NAME[field]
    reader = {1: packets.read1ByteTxRx, 2: packets.read2ByteTxRx}[f.size]
    for _ in range(PING_TRIES):
        value, result, _ = reader(handler, dxl_id, f.address)
        if result == sdk.COMM_SUCCESS:
            return value
        handler.clearPort()
    return None


def _check_servos(report: DoctorReport, config: SerialConfig, handler, scan_bauds: bool) -> None:
    packets = sdk.PacketHandler(2.0)
    corrupt: list[str] = []
    for joint, servo in config.servos.items():
        model, result = _ping(packets, handler, servo.id)
        if model is None:
            if result == sdk.COMM_RX_CORRUPT:
                corrupt.append(f"{servo.id} ({joint})")
            report.servos.append(
                ServoReport(
                    joint,
                    servo.id,
                    servo.model,
                    False,
                    problem="no answer" if result != sdk.COMM_RX_CORRUPT else "garbled answers",
                )
            )
            continue
        fields = ("firmware_version", "present_input_voltage", "present_temperature", "hardware_error_status")
        values = [_read(packets, handler, servo.id, f) for f in fields]
        if None in values:
            report.servos.append(ServoReport(joint, servo.id, servo.model, True, model,
                                             problem="answers pings but not reads (garbled or late replies)"))
            continue
        firmware, volts, celsius, bits = values
        volts *= ct.VOLTAGE_UNIT
        problems = []
        if model != servo.model:
            problems.append(
                f"is a {ct.model_name(model)} ({model}), config says {ct.model_name(servo.model)}"
            )
        if not config.min_voltage <= volts <= config.max_voltage:
            problems.append(f"supply {volts:.1f} V outside [{config.min_voltage}, {config.max_voltage}] V")
        if celsius > config.max_temperature:
            problems.append(f"{celsius} C, above {config.max_temperature} C")
        if bits:
            problems.append(f"hardware error: {ct.hardware_error_meaning(bits)}")
        report.servos.append(
            ServoReport(
                joint, servo.id, servo.model, True, model, firmware, volts, celsius, bits, "; ".join(problems)
            )
        )
        if bits:
            report.hints.append(
                f"servo {servo.id} ({joint}): {ct.hardware_error_meaning(bits)}: {ct.hardware_error_advice(bits)}"
            )
    if corrupt:
        report.hints.append(
            f"servo {', '.join(corrupt)}: replies are garbled while other servos answer cleanly: "
            "two servos probably share this id; connect them one at a time and give each its own id"
        )
    missing = [s for s in report.servos if not s.found and s.problem == "no answer"]
    if not missing:
        return
    found_any = any(s.found for s in report.servos)
    # A broadcast ping (about 0.8 s) finds servos whose id is not in the config; pointless on a silent bus.
    present, result = packets.broadcastPing(handler) if found_any else ({}, sdk.COMM_RX_TIMEOUT)
    strangers = (
        sorted(set(present) - {s.id for s in config.servos.values()}) if result == sdk.COMM_SUCCESS else []
    )
    if strangers:
        names = ", ".join(f"{i} ({ct.model_name(present[i][0])})" for i in strangers)
        wanted = ", ".join(f"{s.id} ({s.joint})" for s in missing)
        report.hints.append(
            f"servo id {names} answers but is not in the config, while {wanted} is missing: "
            "a servo with the wrong id? set its ID (address 7) with DYNAMIXEL Wizard"
        )
    if found_any:
        names = ", ".join(f"{s.id} ({s.joint})" for s in missing)
        report.hints.append(
            f"servo {names}: no answer at {config.baud_rate} bit/s while the others answer: check its "
            "cable and daisy chain, or its id and baud rate (connect it alone and scan)"
        )
    if scan_bauds:
        _scan_other_bauds(report, config, handler, packets, [s.id for s in missing], found_any)


def _scan_other_bauds(
    report: DoctorReport, config: SerialConfig, handler, packets, ids: list[int], found_any: bool
) -> None:
    """Ping the missing ids at every other Dynamixel baud rate; a hit names the rate they are set to."""
    hits: dict[int, list[int]] = {}
    remaining = list(ids)
    # The usual suspects first: the factory default 57600, then the fast rates.
    rates = sorted(ct.BAUD_RATES.values(), key=lambda r: (r != 57_600, -r))
    for rate in rates:
        if not remaining:
            break
        if rate == config.baud_rate or not handler.setBaudRate(rate):
            continue
        for dxl_id in list(remaining):
            model, _, _ = packets.ping(handler, dxl_id)
            if model:
                hits.setdefault(rate, []).append(dxl_id)
                remaining.remove(dxl_id)
    handler.setBaudRate(config.baud_rate)
    for rate, found in hits.items():
        which = ", ".join(map(str, found))
        report.hints.append(
            f"servo {which} answer at {rate} bit/s, not {config.baud_rate}: "
            f"set [serial] baud_rate = {rate}, or set their Baud Rate (address 8) to code "
            f"{config.baud_code} with DYNAMIXEL Wizard"
        )
    if not hits and not found_any:
        report.hints.append(
            f"no servo answers at any baud rate on {report.port}: check power (the servos' LEDs "
            "blink at power-on), the adapter's TTL/RS-485 setting, and that this is the bus port"
        )
