"""``SerialRobot``: the physical robot's driver. Servos on a Dynamixel bus (head, arm, optionally the
wheels), wheels on it or on CAN, cameras, a playground: it receives them all (the port, the cameras,
how to build the wheels and the playground) and builds none of them from a mode flag.
``SerialRobot.from_config`` is the factory of the real robot from its robot.toml; the emulated robot
(backends/emulated) is another factory of the same driver."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from backends.serial.cameras import CameraSource, OpenCVStereoSource, StaticCameraSource
from backends.serial.config import SerialConfig
from backends.serial.devices import DynamixelWheels, OperatorPlayground, SerialArm, SerialHead
from backends.serial.dynamixel import tables as ct
from backends.serial.dynamixel.bus import ServoBus
from backends.serial.dynamixel.calibration import ServoCalibration, load_calibration
from backends.serial.dynamixel.chain import PositionChain
from backends.serial.operator import TerminalPrompt
from backends.serial.rectify import rectifying_source
from robot_hal import (
    ARM_JOINTS,
    HEAD_JOINTS,
    WHEELS,
    Clock,
    ConfigError,
    DeviceFaultError,
    HalConnectionError,
    HalError,
    Playground,
    Robot,
    RobotDescription,
    StereoCameraModel,
    WallClock,
    WheelBase,
)
from robot_hal.configfile import build, read_robot_toml
from robot_hal.signals import signals_held

log = logging.getLogger("backends.serial")

POSITION_JOINTS = HEAD_JOINTS + ARM_JOINTS
NO_CONFIG = ("serial backend: the real robot needs its own robot TOML: pass --config config/robot.toml "
             "(start from config/robot.example.toml), or use --backend emulated")

# Parts that need the robot's bus, clock, lifecycle and counters are passed as builders of them.
WheelsBuilder = Callable[["SerialRobot"], WheelBase]
PlaygroundBuilder = Callable[["SerialRobot"], Playground]


@dataclass(frozen=True)
class SerialRobotConfig:
    """A robot TOML of the servo bus, read: the body, the driver's ``[serial]`` table, and the tables
    that other parts type when they are used (``[can]`` by the ODrive driver, only for ODrive wheels;
    ``[sim]`` by the emulated robot's twin)."""

    description: RobotDescription
    serial: SerialConfig
    backend: str | None  # the file's own ``backend`` key, if it has one
    source: Path
    can_table: dict | None = None
    sim_table: dict | None = None


def load_config(path: Path) -> SerialRobotConfig:
    """The ``[robot]`` and ``[serial]`` tables of a robot TOML, and its ``[can]`` and ``[sim]`` tables
    untyped. Relative paths in ``[serial]`` are made relative to the file."""
    data = read_robot_toml(path)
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
    return SerialRobotConfig(description, config, data.get("backend"), path, data.get("can"), data.get("sim"))


def servo_calibration(description: RobotDescription, config: SerialConfig,
                      calibrating: bool = False) -> dict[str, ServoCalibration]:
    """Every servo joint's calibration: the config's calibration file, defaults where it is silent.
    ``calibrating`` (a servo calibration's session, which reads raw ticks): a file that is missing or
    unreadable gives the defaults instead of an error."""
    servo_joints = POSITION_JOINTS + (("m1", "m2") if config.wheels == "dynamixel" else ())
    specs = {**description.head, **description.arm, **description.wheels}
    ids = {n: config.servos[n].id for n in servo_joints}
    try:
        return load_calibration(config.calibration, ids, specs, POSITION_JOINTS)
    except ConfigError:
        if not calibrating:
            raise
        return load_calibration(None, ids, specs, POSITION_JOINTS)


def camera_source(description: RobotDescription, config: SerialConfig, clock: Clock,
                  source: CameraSource | None = None, raw: bool = False) -> tuple[CameraSource, StereoCameraModel]:
    """The head's cameras (``source``, else those ``[serial.cameras]`` names) and their model; with a
    stereo calibration in the config (and not ``raw``) the frames are rectified and the model is the
    calibration's rectified one (backends/serial/rectify.py)."""
    cam, cfg = description.camera, config.cameras
    if source is None:
        if cfg.kind == "static-test-double":
            source = StaticCameraSource(cam.width, cam.height, clock)
        else:
            source = OpenCVStereoSource(cfg.left, cfg.right, cam.width, cam.height, clock,
                                        side_by_side=cfg.side_by_side, flush=cfg.flush_grabs)
    if cfg.calibration is not None and not raw:
        return rectifying_source(source, cfg.calibration, cam)
    return source, cam.model()


def dynamixel_wheels(robot: SerialRobot) -> WheelBase:
    """Two wheel servos in velocity mode on the robot's own bus."""
    return DynamixelWheels(
        robot.description.specs("wheels"),
        robot.bus,
        {n: robot.calibration[n] for n in ("m1", "m2")},
        robot.config.bus_watchdog_s,
        robot.config.return_delay_us,
        robot.clock,
        robot.lifecycle,
        robot.counters,
        robot.description.deadman_s,
    )


def odrive_wheels(can_table: dict | None, source: str) -> WheelsBuilder:
    """ODrive wheels on CAN from the ``[can]`` table (backends.serial.odrive, imported only when chosen)."""
    if can_table is None:
        raise ConfigError(f'{source}: can: missing table (serial.wheels = "odrive" needs it)')
    try:
        from backends.serial import odrive as can_backend
    except ImportError as e:
        raise HalError(f'serial.wheels = "odrive" needs backends.serial.odrive and python-can ({e})') from e
    config = build(can_backend.CanConfig, can_table, source=source, key="can")

    def make(robot: SerialRobot) -> WheelBase:
        d = robot.description
        return can_backend.OdriveWheelBase(config, d.specs("wheels"), robot.clock, robot.lifecycle, robot.counters,
                                           deadman_s=d.deadman_s)

    return make


def wheels_for(config: SerialConfig, can_table: dict | None, source: str) -> WheelsBuilder:
    return dynamixel_wheels if config.wheels == "dynamixel" else odrive_wheels(can_table, source)


class SerialRobot(Robot):
    backend = "serial"
    # None: the real robot has no shipped description; it needs its own robot.toml.
    default_config = None

    @classmethod
    def diagnose(cls, config: Path | None = None, **options):
        from backends.serial.doctor import diagnose  # the tools are imported only when asked for

        return diagnose(config, **options)

    @classmethod
    def servo_calibrator(cls):
        from backends.serial.servo_calibrator import ServoCalibrator

        return ServoCalibrator()

    @classmethod
    def motor_setup(cls):
        from backends.serial.motor_setup import MotorSetup

        return MotorSetup()

    @classmethod
    def port_finder(cls, lister=None, **options):
        """``devlearn find-port``: this machine's serial ports and which vanished (``lister``: what lists
        them, pyserial's by default; ``by_id``: the folder of stable names)."""
        from backends.serial.ports import PortFinder

        return PortFinder(lister, **options)

    @classmethod
    def camera_finder(cls, capture=None, **options):
        """``devlearn find-cameras``: the cameras OpenCV opens here (``capture``: what opens a device,
        ``cv2.VideoCapture`` by default; ``dev``, ``indices``: where and how far to look)."""
        from backends.serial.camera_finder import CameraFinder

        return CameraFinder(capture, **options)

    def __init__(
        self,
        description: RobotDescription,
        config: SerialConfig,
        *,
        port: str,
        clock: Clock,
        cameras: CameraSource,
        camera_model: StereoCameraModel,
        wheels: WheelsBuilder,
        playground: PlaygroundBuilder,
        calibration: Mapping[str, ServoCalibration] | None = None,
    ):
        super().__init__(clock, description.name)
        self.description = description
        self.config = config
        specs = {**description.head, **description.arm, **description.wheels}
        self.calibration = dict(calibration) if calibration is not None else servo_calibration(description, config)
        names = {c.id: n for n, c in self.calibration.items()}
        self.bus = ServoBus(port, config.baud_rate, names, self.counters, config.retries,
                            config.reply_allowance_s)
        self.chain = PositionChain(
            self.bus,
            config,
            {n: self.calibration[n] for n in POSITION_JOINTS},
            specs,
            self.clock,
            on_read=self._on_read,
        )
        self.cameras = cameras
        self.head = SerialHead(
            description.specs("head"), self.chain, cameras, camera_model, self.clock, self.lifecycle, self.counters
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
        self.base = wheels(self)
        self.playground = playground(self)
        self._health_due = -math.inf
        self._warned: set[str] = set()
        self.health_polls = 0

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, **options) -> SerialRobot:
        """The real robot from its robot.toml. Options: ``port`` (overrides the file's), ``clock``,
        ``cameras`` (a CameraSource), ``prompt`` (answers the operator prompts), ``raw_cameras``
        (no rectification, for a stereo calibration's capture), ``calibrating`` (a servo calibration's
        session: the config's calibration file need not exist yet)."""
        if path is None:
            raise ConfigError(NO_CONFIG)
        path = Path(path)
        loaded = load_config(path)
        description, config = loaded.description, loaded.serial
        if loaded.backend not in (None, "serial"):
            raise ConfigError(f"{path}: is a config of the {loaded.backend!r} backend (use --backend "
                              f"{loaded.backend}), not of the real robot")
        options.pop("gui", None)  # a sim option the shared CLI arguments may pass
        unknown = set(options) - {"port", "clock", "cameras", "prompt", "raw_cameras", "calibrating"}
        if unknown:
            raise ConfigError(f"serial backend: unknown option {sorted(unknown)[0]!r}")
        clock = options.get("clock") or WallClock()
        cameras, model = camera_source(description, config, clock, options.get("cameras"),
                                       raw=bool(options.get("raw_cameras")))
        prompt = options.get("prompt") or TerminalPrompt()
        return cls(
            description,
            config,
            port=str(options.get("port") or config.port),
            clock=clock,
            cameras=cameras,
            camera_model=model,
            wheels=wheels_for(config, loaded.can_table, str(path)),
            playground=lambda robot: OperatorPlayground(description.regions, prompt, parts=robot),
            calibration=servo_calibration(description, config, bool(options.get("calibrating"))),
        )

    def diagnostics(self) -> dict:
        """What the run report records beside the safety counters: the bus's traffic and retries."""
        return {
            "bus": {
                "port": self.bus.port_name,
                "retries": self.counters.retries,
                "lost_servos": sorted(self.bus.lost),
                "sync_reads": self.chain.reads,
                "sync_writes": self.chain.writes,
            }
        }

    # -- the control cycle -----------------------------------------------------------------------
    @contextmanager
    def control_cycle(self) -> Iterator[None]:
        """Head and arm commands inside share one sync read and go out in one sync write at the end."""
        with self.chain.cycle():
            yield

    def _on_read(self) -> None:
        """After every fresh read of the chain: the wheels' deadman, and the health poll when due."""
        if self.lifecycle.state != "enabled":
            return
        self.base.service()
        period = self.config.health_period_s
        if period > 0 and self.clock.now() >= self._health_due:
            self._health_due = self.clock.now() + period
            self.check_health()

    def check_health(self) -> None:
        """One sync read of every servo's input voltage and temperature (addresses 144-146); a servo
        whose alert bit is set, or a reading beyond the config's limits, raises DeviceFaultError
        (the run stops, torque goes off on the way out). Near a limit: a warning, once per servo.
        Wheels on a bus of their own (ODrive on CAN) are supervised there: a fault latched by their
        supervisor (a silent node, an axis error) is raised here too, whether the wheels are in use or not."""
        fault = getattr(self.base, "fault", None)
        if fault is not None:
            raise fault
        cfg = self.config
        ids = {s.id: n for n, s in cfg.servos.items()}
        replies = self.bus.sync_read(ids, ct.BY_NAME["present_input_voltage"].address, 3)
        self.health_polls += 1
        for dxl_id, (data, error) in replies.items():
            if error & ct.ERR_ALERT:
                raise self.bus.hardware_fault(dxl_id)
            where = self.bus.describe(dxl_id)
            volts = int.from_bytes(data[0:2], "little") * ct.VOLTAGE_UNIT
            celsius = data[2]
            if not cfg.min_voltage <= volts <= cfg.max_voltage:
                raise DeviceFaultError(where, f"input voltage {volts:.1f} V outside [{cfg.min_voltage}, "
                                              f"{cfg.max_voltage}] V during the run: check the supply")
            if celsius > cfg.max_temperature:
                raise DeviceFaultError(where, f"temperature {celsius} C above {cfg.max_temperature} C during "
                                              "the run: let it cool down and check what loads it")
            near = (min(volts - cfg.min_voltage, cfg.max_voltage - volts) <= cfg.warn_margin
                    or celsius >= cfg.max_temperature - cfg.warn_margin)
            if near and where not in self._warned:
                self._warned.add(where)
                log.warning("%s: %.1f V, %d C: near the limits [%s, %s] V, %s C", where, volts, celsius,
                            cfg.min_voltage, cfg.max_voltage, cfg.max_temperature)

    # -- lifecycle hooks -------------------------------------------------------------------------
    def _connect(self) -> None:
        try:
            self.bus.open()
            self._check_servos()
            self.chain.configure()
            if isinstance(self.base, DynamixelWheels):
                self.base.connect()
            else:
                _call(self.base, "connect")
            self.cameras.open()
        except BaseException:
            # A servo may still be torqued (a killed run's; a half-done configure): limp, then release,
            # and a second Ctrl-C or SIGTERM waits until that is done.
            with signals_held():
                try:
                    self._limp()
                finally:
                    self._release()
            raise

    def _limp(self) -> None:
        """Best effort, when connect failed: torque off on every servo of the config that answers."""
        if not self.bus.is_open:
            return
        if not isinstance(self.base, DynamixelWheels):
            try:
                _call(self.base, "disable")
            except Exception as e:  # noqa: BLE001 - the servos must still go limp
                log.debug("limp: wheels: %s", e)
        for name, servo in self.config.servos.items():
            # Wheels: clear a fired watchdog (it refuses goals), zero the velocity; then torque off.
            steps = (("bus_watchdog", 0), ("goal_velocity", 0)) if name in WHEELS else ()
            for field, value in (*steps, ("torque_enable", 0)):
                try:
                    self.bus.write(servo.id, field, value, check_alert=False, retries=1)
                except Exception as e:  # noqa: BLE001 - the rest must still be tried
                    log.debug("limp: %s", e)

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
                f"servo bus {self.bus.port_name} at {self.config.baud_rate} bit/s: no answer from "
                f"servo {', '.join(missing)} (run `devlearn doctor` to scan ids and baud rates)"
            )
        torqued = [f"{s.id} ({n})" for n, s in self.config.servos.items()
                   if self.bus.read(s.id, "torque_enable", check=False)]
        if torqued:
            # A run that was killed (SIGKILL, a power cut of the host) could not turn them off.
            log.warning("servo %s: torque was still on (a previous run did not end cleanly); turning it off",
                        ", ".join(torqued))
            self._limp()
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
            except BaseException as e:  # noqa: BLE001 - the servos must still go limp, even on Ctrl-C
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
                self.bus.close()


def _call(obj, method: str) -> None:
    fn = getattr(obj, method, None)
    if callable(fn):
        fn()
