"""``SerialRobot``: the physical robot (servos on a Dynamixel bus, wheels on it or on CAN, OpenCV cameras),
or the same driver against the in-process servo emulator when ``[serial] port = "emulator"``."""

from __future__ import annotations

import dataclasses
import importlib
import json
import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from devlearn_config import shipped

from robot_hal import (
    ARM_JOINTS,
    HEAD_JOINTS,
    Clock,
    ConfigError,
    DeviceFaultError,
    HalConnectionError,
    HalError,
    Robot,
    RobotDescription,
    WallClock,
    WheelBase,
)
from robot_hal.configfile import build, read_toml

from ..dxl_emulator import DxlBusEmulator, Faults, ServoSpec
from ..dxl_emulator import control_table as ct
from ..dxl_emulator.clock import ScaledClock
from .bus import ServoBus
from .calibration import ServoCalibration, load_calibration
from .cameras import CameraSource, OpenCVStereoSource, StaticCameraSource
from .chain import PositionChain
from .config import SerialConfig
from .devices import DynamixelWheels, OperatorPlayground, SerialArm, SerialHead
from .operator import TerminalPrompt
from .rectify import rectifying_source

log = logging.getLogger("backends.serial")

DEFAULT_CONFIG = shipped("emulated.toml")
POSITION_JOINTS = HEAD_JOINTS + ARM_JOINTS


def load_config(path: Path) -> tuple[RobotDescription, SerialConfig, dict]:
    """The ``[robot]`` and ``[serial]`` tables of a robot TOML, and the raw file (for ``[can]``)."""
    data = read_toml(path)
    for table in ("robot", "serial"):
        if table not in data:
            raise ConfigError(f"{path}: {table}: missing table")
    description = build(RobotDescription, data["robot"], source=str(path), key="robot")
    config = build(SerialConfig, data["serial"], source=str(path), key="serial")
    if config.calibration is not None and not config.calibration.is_absolute():
        config = dataclasses.replace(config, calibration=(path.parent / config.calibration).resolve())
    stereo = config.cameras.calibration
    if stereo is not None and not stereo.is_absolute():
        cameras = dataclasses.replace(config.cameras, calibration=(path.parent / stereo).resolve())
        config = dataclasses.replace(config, cameras=cameras)
    final = config.emulator.final_state
    if final is not None and not final.is_absolute():
        emulator = dataclasses.replace(config.emulator, final_state=(path.parent / final).resolve())
        config = dataclasses.replace(config, emulator=emulator)
    return description, config, data


def servo_calibration(description: RobotDescription, config: SerialConfig) -> dict[str, ServoCalibration]:
    """Every servo joint's calibration: the config's calibration file, defaults where it is silent."""
    servo_joints = POSITION_JOINTS + (("m1", "m2") if config.wheels == "dynamixel" else ())
    specs = {**description.head, **description.arm, **description.wheels}
    ids = {n: config.servos[n].id for n in servo_joints}
    return load_calibration(config.calibration, ids, specs, POSITION_JOINTS)


def emulated_bus(
    description: RobotDescription,
    config: SerialConfig,
    calibration: dict[str, ServoCalibration],
    seed: int = 0,
    sleep: bool | None = None,
    clock: ScaledClock | None = None,
) -> DxlBusEmulator:
    """The emulated servo chain a config describes (not started): its servos at their home pose,
    the ``[serial.emulator]`` settings and faults (seeded), on ``clock`` (default: a clock at the
    configured time scale)."""
    emu = config.emulator
    joints = {**description.head, **description.arm}
    specs = []
    for name, servo in config.servos.items():
        # Power-on pose: the home pose, where the robot was left when it was switched off.
        home = joints[name].home if name in joints else 0.0
        specs.append(
            ServoSpec(
                servo.id,
                servo.model,
                config.baud_code,
                position=calibration[name].to_ticks(home),
                voltage=emu.voltage,
                temperature=emu.temperature,
            )
        )
    f = emu.faults
    faults = Faults(f.drop_byte_rate, f.corrupt_byte_rate, f.corrupt_packet_rate, seed=seed)
    clock = clock or ScaledClock(emu.time_scale)
    bus = DxlBusEmulator(
        specs,
        wire_time=emu.wire_time,
        sleep=emu.sleep if sleep is None else sleep,
        faults=faults,
        clock=clock.now,
        time_scale=clock.scale,
    )
    if f.unplug_id >= 0:
        if f.unplug_id not in {s.dxl_id for s in specs}:
            raise ConfigError(f"serial.emulator.faults.unplug_id: no servo {f.unplug_id} on the bus")
        bus.unplug_at[f.unplug_id] = clock.now() + f.unplug_after_s
    return bus


class SerialRobot(Robot):
    backend = "serial"
    # Without a config: the emulated robot (the real one needs its own config/robot.toml).
    default_config = DEFAULT_CONFIG

    def __init__(
        self,
        description: RobotDescription,
        config: SerialConfig,
        *,
        clock: Clock | None = None,
        cameras: CameraSource | None = None,
        prompt: Callable[[str], None] | None = None,
        can_table: dict | None = None,
        sim_table: dict | None = None,
        seed: int = 0,
        source: str = "<config>",
    ):
        if clock is None:
            # The emulated robot runs on the emulator's (possibly sped-up) timeline; hardware on the wall.
            clock = ScaledClock(config.emulator.time_scale) if config.emulated else WallClock()
        super().__init__(clock, description.name)
        self.description = description
        self.config = config
        specs = {**description.head, **description.arm, **description.wheels}
        self.calibration = servo_calibration(description, config)
        names = {c.id: n for n, c in self.calibration.items()}
        self.emulator: DxlBusEmulator | None = None
        self.twin = None
        if config.emulated:
            self.emulator = self._build_emulator(seed)
        if config.cameras.kind == "twin":
            self.twin = self._build_twin(sim_table or {}, seed, source)
        if config.emulated and config.wheels == "odrive" and config.emulator.time_scale != 1.0:
            raise ConfigError(
                f"{source}: serial.emulator.time_scale: ODrive wheels on CAN run on the wall clock; "
                "set time_scale = 1 with wheels = \"odrive\""
            )
        self.bus = ServoBus(config.port, config.baud_rate, names, self.counters, config.retries)
        self.chain = PositionChain(
            self.bus,
            config,
            {n: self.calibration[n] for n in POSITION_JOINTS},
            specs,
            self.clock,
            on_read=self._service_wheels,
        )
        cam_cfg = description.camera
        self.cameras = cameras or self._build_cameras()
        camera_model = cam_cfg.model()
        if config.cameras.calibration is not None:
            # Rectified frames and the calibration's rectified model (backends/serial/rectify.py).
            self.cameras, camera_model = rectifying_source(self.cameras, config.cameras.calibration, cam_cfg)
        self.head = SerialHead(
            description.specs("head"),
            self.chain,
            self.cameras,
            camera_model,
            self.clock,
            self.lifecycle,
            self.counters,
        )
        gripper_model = ct.MODELS[config.servos["gripper"].model]
        self.arm = SerialArm(
            description.specs("arm"),
            self.chain,
            config.touch_current,
            gripper_model.current_unit_a,
            self.clock,
            self.lifecycle,
            self.counters,
        )
        if config.wheels == "dynamixel":
            self.base: WheelBase = DynamixelWheels(
                description.specs("wheels"),
                self.bus,
                {n: self.calibration[n] for n in ("m1", "m2")},
                config.bus_watchdog_s,
                config.return_delay_us,
                self.clock,
                self.lifecycle,
                self.counters,
                description.deadman_s,
            )
        else:
            self.base = _odrive_wheels(
                can_table, description, self.clock, self.lifecycle, self.counters, source
            )
        self._oracle = None
        if self.twin is not None:
            from ..twin import TwinOracle, TwinPlayground

            self.playground = TwinPlayground(self.twin, self.arm, self.clock, self.lifecycle, description.regions)
            self._oracle = TwinOracle(self.twin, self.arm, self.clock, self.lifecycle)
        elif self.emulator is not None:
            # Bus-only emulation: no world to put toys in, so the requests are only logged.
            quiet = prompt or (lambda text: log.info("emulated caretaker (no twin): %s", text))
            self.playground = OperatorPlayground(description.regions, quiet)
        else:
            self.playground = OperatorPlayground(description.regions, prompt or TerminalPrompt(), parts=self)

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, **options) -> SerialRobot:
        """Options: ``clock``, ``cameras`` (a CameraSource), ``prompt`` (operator prompts), ``port``
        (overrides the file's port, e.g. an emulator's pty)."""
        path = Path(path) if path is not None else DEFAULT_CONFIG
        description, config, data = load_config(path)
        if "port" in options:
            config = dataclasses.replace(config, port=str(options.pop("port")))
            if config.cameras.kind == "twin" and not config.emulated:
                # An emulator in another process: the twin cannot read its servos, so no rendered view.
                log.warning("serial: port %s is not the in-process emulator; cameras fall back to the "
                            "static test pattern", config.port)
                cams = dataclasses.replace(config.cameras, kind="static-test-double")
                config = dataclasses.replace(config, cameras=cams)
        options.pop("gui", None)  # a sim option the shared CLI arguments may pass
        unknown = set(options) - {"clock", "cameras", "prompt"}
        if unknown:
            raise ConfigError(f"serial backend: unknown option {sorted(unknown)[0]!r}")
        return cls(description, config, can_table=data.get("can"), sim_table=data.get("sim"), seed=seed,
                   source=str(path), **options)

    def diagnostics(self) -> dict:
        """What the run report records beside the safety counters: the bus's traffic and retries, and
        for the emulated robot its time scale and how well the twin kept up."""
        out = {
            "bus": {
                "port": self.bus.port_name,
                "retries": self.counters.retries,
                "lost_servos": sorted(self.bus.lost),
                "sync_reads": self.chain.reads,
                "sync_writes": self.chain.writes,
            }
        }
        if self.emulator is not None:
            stats = self.emulator.stats
            out["emulator"] = {
                "time_scale": self.emulator.time_scale,
                "instructions": stats.instructions,
                "status_packets": stats.status_packets,
                "bytes_to_host": stats.bytes_to_host,
                "bytes_from_host": stats.bytes_from_host,
                "wire_time_s": round(stats.wire_time_s, 3),
            }
        if self.twin is not None:
            t = self.twin
            out["twin"] = {
                "physics_steps": t.steps,
                "servo_blocks": t.blocks,
                "at_rest_s": round(t.rested_s, 3),
                "dropped_s": round(t.dropped_s, 3),
                "failed_placements": self.playground.failed_placements,
            }
        return out

    @property
    def oracle(self):
        """The twin's ground truth when the robot is emulated with one (evaluation only); else None."""
        return self._oracle

    def _build_emulator(self, seed: int) -> DxlBusEmulator:
        clock = self.clock if isinstance(self.clock, ScaledClock) else None
        return emulated_bus(self.description, self.config, self.calibration, seed, clock=clock)

    def _build_twin(self, sim_table: dict, seed: int, source: str):
        if self.emulator is None:
            raise ConfigError(f'{source}: serial.cameras.kind = "twin" needs serial.port = "emulator"')
        from ..sim.config import SimConfig
        from ..twin import DigitalTwin

        sim = build(SimConfig, sim_table, source=source, key="sim")
        return DigitalTwin(self.description, sim, self.calibration, seed=seed)

    def _build_cameras(self) -> CameraSource:
        cam, cfg = self.description.camera, self.config.cameras
        if cfg.kind == "twin":
            from ..twin import TwinCameraSource

            return TwinCameraSource(self.twin, cam.model(), self.clock)
        if cfg.kind == "static-test-double":
            return StaticCameraSource(cam.width, cam.height, self.clock)
        return OpenCVStereoSource(
            cfg.left,
            cfg.right,
            cam.width,
            cam.height,
            self.clock,
            side_by_side=cfg.side_by_side,
            flush=cfg.flush_grabs,
        )

    # -- the control cycle -----------------------------------------------------------------------
    @contextmanager
    def control_cycle(self) -> Iterator[None]:
        """Head and arm commands inside share one sync read and go out in one sync write at the end."""
        with self.chain.cycle():
            yield

    def _service_wheels(self) -> None:
        if self.lifecycle.state == "enabled":
            self.base._service()

    # -- lifecycle hooks -------------------------------------------------------------------------
    def _connect(self) -> None:
        try:
            if self.emulator is not None:
                self.emulator.start()
                self.bus.port_name = self.emulator.port
                if self.twin is not None:
                    self.twin.attach(self.emulator)
                    self.chain.before_read = self.twin.catch_up
            self.bus.open()
            self._check_servos()
            self.chain.configure()
            if isinstance(self.base, DynamixelWheels):
                self.base.connect()
            else:
                _call(self.base, "connect")
            self.cameras.open()
        except BaseException:
            self._release()
            raise

    def _check_servos(self) -> None:
        """Every configured servo answers, is the model the config names, and is healthy."""
        missing = []
        for name, servo in self.config.servos.items():
            try:
                model, _firmware = self.bus.ping(servo.id)
            except HalConnectionError:
                missing.append(f"{servo.id} ({name})")
                continue
            if model != servo.model:
                raise ConfigError(
                    f"servo {servo.id} ({name}): is a {ct.model_name(model)} ({model}), the config "
                    f"says {ct.model_name(servo.model)} ({servo.model})"
                )
        if missing:
            raise HalConnectionError(
                f"servo bus {self.config.port} at {self.config.baud_rate} bit/s: no answer from "
                f"servo {', '.join(missing)} (run `devlearn doctor` to scan ids and baud rates)"
            )
        for servo in self.config.servos.values():
            where = self.bus.describe(servo.id)
            bits = self.bus.read(servo.id, "hardware_error_status", check=False)
            if bits:
                raise self.bus.hardware_fault(servo.id)
            volts = self.bus.read(servo.id, "present_input_voltage", check=False) * ct.VOLTAGE_UNIT
            if not self.config.min_voltage <= volts <= self.config.max_voltage:
                raise DeviceFaultError(
                    where,
                    f"input voltage {volts:.1f} V outside [{self.config.min_voltage}, "
                    f"{self.config.max_voltage}] V: check the supply",
                )
            celsius = self.bus.read(servo.id, "present_temperature", check=False)
            if celsius > self.config.max_temperature:
                raise DeviceFaultError(
                    where, f"temperature {celsius} C above {self.config.max_temperature} C: let it cool down"
                )

    def _enable(self) -> None:
        self.chain.enable()
        if isinstance(self.base, DynamixelWheels):
            self.base.enable()
        else:
            _call(self.base, "enable")

    def _disable(self) -> None:
        errors = []
        if isinstance(self.base, DynamixelWheels):
            errors += self.base.torque_off()
        else:
            try:
                _call(self.base, "disable")
            except Exception as e:  # noqa: BLE001 - the servos must still go limp
                errors.append(e)
        errors += self.chain.torque_off()
        if errors:
            raise errors[0]

    def _close(self) -> None:
        self._release()

    def _release(self) -> None:
        try:
            self.cameras.close()
        finally:
            try:
                if not isinstance(self.base, DynamixelWheels):
                    _call(self.base, "close")
            finally:
                try:
                    self.bus.close()
                finally:
                    self._stop_emulator()

    def _stop_emulator(self) -> None:
        if self.emulator is None:
            return
        try:
            path = self.config.emulator.final_state
            if path is not None and self.emulator.port:
                state = {str(i): s for i, s in self.emulator.snapshot().items()}
                Path(path).write_text(json.dumps(state, indent=1))
        finally:
            try:
                if self.twin is not None:
                    self.twin.detach()
            finally:
                self.emulator.stop()


def _call(obj, method: str) -> None:
    fn = getattr(obj, method, None)
    if callable(fn):
        fn()


def _odrive_wheels(can_table, description, clock, lifecycle, counters, source: str) -> WheelBase:
    """ODrive wheels on CAN from the ``[can]`` table (backends.can, imported only when chosen)."""
    if can_table is None:
        raise ConfigError(f'{source}: can: missing table (serial.wheels = "odrive" needs it)')
    try:
        can_backend = importlib.import_module("backends.can")
    except ImportError as e:
        raise HalError(f'serial.wheels = "odrive" needs backends.can and python-can ({e})') from e
    cls = getattr(can_backend, "OdriveWheelBase", None)
    if cls is None:
        raise HalError("backends.can has no OdriveWheelBase")
    config = build(can_backend.CanConfig, can_table, source=source, key="can")
    return cls(
        config, description.specs("wheels"), clock, lifecycle, counters, deadman_s=description.deadman_s
    )
