"""``EmulatedRobot``: the real serial driver against the Dynamixel emulator, on a pseudo-terminal.

A backend of its own, as python-can registers ``virtual``: this factory builds the emulated servo
chain the config's ``[serial]`` table describes, starts it at connect and hands its pty to the
driver as the port, and (``[emulator] world = "twin"``) plays it in a digital twin that renders the
cameras and acts as the caretaker. Everything between the HAL and the pty is ``SerialRobot``'s.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path

from devlearn_config import shipped

from backends.emulated import eeprom
from backends.emulated.cameras import FreezingCameraSource
from backends.emulated.clock import HostClock, ScaledClock
from backends.emulated.config import EmulatorConfig, load_config
from backends.emulated.dynamixel import DxlBusEmulator, Faults, ScheduledFault, ServoSpec
from backends.emulated.odrive import wiring as can_nodes
from backends.serial import SerialConfig, SerialRobot, ServoCalibration, camera_source, servo_calibration
from backends.serial.cameras import CameraSource
from backends.serial.devices import OperatorPlayground
from backends.serial.robot import wheels_for
from robot_hal import Clock, ConfigError, RobotDescription
from robot_hal.configfile import build

log = logging.getLogger("backends.emulated")

DEFAULT_CONFIG = shipped("emulated.toml")
# Faults of [[emulator.faults.events]] that strike the cameras, not the servo bus.
CAMERA_FAULTS = ("frozen_camera",)


def emulated_bus(
    description: RobotDescription,
    config: SerialConfig,
    emulator: EmulatorConfig,
    calibration: dict[str, ServoCalibration],
    seed: int = 0,
    sleep: bool | None = None,
    clock: HostClock | ScaledClock | None = None,
) -> DxlBusEmulator:
    """The emulated servo chain a config describes (not started): its servos at their home pose,
    the ``[emulator]`` settings and faults (seeded), on ``clock`` (default: the configured one)."""
    joints = {**description.head, **description.arm}
    kept = eeprom.load(emulator.eeprom, config) if emulator.eeprom is not None else {}
    specs = []
    for name, servo in config.servos.items():
        # Power-on pose: the home pose, where the robot was left when it was switched off.
        home = joints[name].home if name in joints else 0.0
        dxl_id, baud_code = (1, 1) if emulator.factory_fresh else (servo.id, config.baud_code)
        dxl_id, baud_code = kept.get(name, (dxl_id, baud_code))
        specs.append(
            ServoSpec(
                dxl_id,
                servo.model,
                baud_code,
                position=calibration[name].to_ticks(home),
                voltage=emulator.voltage,
                temperature=emulator.temperature,
            )
        )
    f = emulator.faults
    faults = Faults(f.drop_byte_rate, f.corrupt_byte_rate, f.corrupt_packet_rate, seed=seed)
    clock = clock or emulator_clock(emulator)
    if isinstance(clock, HostClock):
        bus = DxlBusEmulator(specs, wire_time=emulator.wire_time, sleep=False, faults=faults, clock=clock.time,
                             advance=clock.advance)
    else:
        bus = DxlBusEmulator(specs, wire_time=emulator.wire_time, sleep=emulator.sleep if sleep is None else sleep,
                             faults=faults, clock=clock.now, time_scale=clock.scale)
    if f.unplug_id >= 0:
        if f.unplug_id not in {s.dxl_id for s in specs}:
            raise ConfigError(f"emulator.faults.unplug_id: no servo {f.unplug_id} on the bus")
        bus.unplug_at[f.unplug_id] = bus.clock() + f.unplug_after_s
    ids = {s.dxl_id for s in specs}
    for event in f.events:
        if event.kind == "can_silent":  # the ODrive nodes' (can_nodes)
            continue
        if event.kind in CAMERA_FAULTS:
            if event.id >= 0:
                raise ConfigError(f"emulator.faults.events: {event.kind}: a camera fault names no servo (id)")
            continue  # EmulatedRobot puts it on the cameras
        if event.id >= 0 and event.id not in ids:
            raise ConfigError(f"emulator.faults.events: {event.kind}: no servo {event.id} on the bus")
        bus.schedule(ScheduledFault(bus.clock() + event.after_s, event.id, event.kind, event.value))
    return bus


def emulator_clock(emulator: EmulatorConfig) -> HostClock | ScaledClock:
    return HostClock() if emulator.clock == "host" else ScaledClock(emulator.time_scale)


class EmulatedRobot(SerialRobot):
    backend = "emulated"
    default_config = DEFAULT_CONFIG

    @classmethod
    def diagnose(cls, config: Path | None = None, **options):
        from backends.emulated.doctor import diagnose

        return diagnose(config, **options)

    @classmethod
    def servo_calibrator(cls):
        from backends.emulated.servo_calibrator import EmulatedServoCalibrator

        return EmulatedServoCalibrator()

    @classmethod
    def motor_setup(cls):
        from backends.emulated.motor_setup import EmulatedMotorSetup

        return EmulatedMotorSetup()

    def __init__(
        self,
        description: RobotDescription,
        config: SerialConfig,
        emulator: EmulatorConfig | None = None,
        *,
        clock: Clock | None = None,
        cameras: CameraSource | None = None,
        prompt: Callable[[str], None] | None = None,
        raw_cameras: bool = False,
        calibrating: bool = False,
        can_table: dict | None = None,
        sim_table: dict | None = None,
        seed: int = 0,
        source: str = "<config>",
        gui: bool = False,
    ):
        emulator = emulator or EmulatorConfig()
        if gui and emulator.world != "twin":
            raise ConfigError(f'{source}: --gui shows the digital twin\'s PyBullet world; emulator.world = '
                              f'"{emulator.world}" has none (set world = "twin")')
        if config.wheels == "odrive" and emulator.clock == "wall" and emulator.time_scale != 1.0:
            raise ConfigError(f"{source}: emulator.time_scale: ODrive wheels on the wall clock run in real time; "
                              'set time_scale = 1, or clock = "host"')
        if config.wheels != "odrive" and any(e.kind == "can_silent" for e in emulator.faults.events):
            raise ConfigError(f'{source}: emulator.faults.events: can_silent needs wheels = "odrive" (ODrive '
                              "nodes on CAN)")
        # The emulated robot runs on the emulator's timeline (unless a test gives it another clock).
        clock = clock or emulator_clock(emulator)
        calibration = servo_calibration(description, config, calibrating)
        self.emulator_config = emulator
        # A clock of the test's own (a wall or a manual one): the servos then move in real time.
        bus_clock = clock if isinstance(clock, HostClock | ScaledClock) else ScaledClock(1.0)
        self.emulator = emulated_bus(description, config, emulator, calibration, seed, clock=bus_clock)
        self.twin = None
        self._oracle = None
        if emulator.world == "twin":
            from backends.emulated.twin import DigitalTwin, TwinCameraSource
            from backends.sim.config import SimConfig

            sim = build(SimConfig, sim_table or {}, source=source, key="sim")
            realtime = not isinstance(bus_clock, HostClock)
            self.twin = DigitalTwin(description, sim, calibration, seed=seed, realtime=realtime, gui=gui)
            cameras = cameras or TwinCameraSource(self.twin, description.camera.model(), clock)
        cams, model = camera_source(description, config, clock, cameras, raw=raw_cameras)
        for event in emulator.faults.events:
            if event.kind == "frozen_camera":
                cams = FreezingCameraSource(cams, self.emulator.clock() + event.after_s, self.emulator.clock)
        super().__init__(
            description,
            config,
            port="",  # the emulator's pty, known once it started (at connect)
            clock=clock,
            cameras=cams,
            camera_model=model,
            wheels=wheels_for(config, can_table, source),
            playground=self._playground(description, prompt),
            calibration=calibration,
        )
        # wheels = "odrive": the nodes on CAN, on the same timeline as the servos.
        nodes = eeprom.power_on_nodes(emulator.eeprom, emulator.factory_fresh) if config.wheels == "odrive" else None
        self.can_nodes = can_nodes.emulated_nodes(can_table, clock, emulator.faults.events, source, nodes) \
            if config.wheels == "odrive" else None
        if isinstance(clock, HostClock):
            clock.settle = self._settle

    def _playground(self, description: RobotDescription, prompt):
        twin = self.twin
        if twin is None:
            # Bus-only emulation: no world to put toys in, so the requests are only logged.
            quiet = prompt or (lambda text: log.info("emulated caretaker (no twin): %s", text))
            return lambda robot: OperatorPlayground(description.regions, quiet)

        def make(robot: SerialRobot):
            from backends.emulated.twin import TwinOracle, TwinPlayground

            self._oracle = TwinOracle(twin, robot.arm, robot.clock, robot.lifecycle)
            return TwinPlayground(twin, robot.arm, robot.clock, robot.lifecycle, description.regions)

        return make

    def _world_to_now(self) -> None:
        if isinstance(self.clock, HostClock):
            self._settle()
        self.twin.catch_up()

    def _replies_done(self) -> bool:
        """The emulator has handled, and answered, every byte the driver sent."""
        return self.emulator.bytes_handled >= self.bus.bytes_sent

    def _settle(self, limit_s: float = 2.0) -> None:
        """Wait (wall) until the emulator has handled every byte the driver sent: what the host did
        so far has happened in emulated time before it advances (see HostClock)."""
        emulator, bus = self.emulator, self.bus
        deadline = None
        while bus.is_open and emulator.port and not self._replies_done():
            if emulator.error is not None:
                return
            now = time.monotonic()
            deadline = deadline or now + limit_s
            if now > deadline:
                log.warning("emulator: %d bytes unhandled after %.1f s", bus.bytes_sent - emulator.bytes_handled,
                            limit_s)
                return
            time.sleep(0.0001)

    @classmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, **options) -> EmulatedRobot:
        """Options: ``clock``, ``cameras`` (a CameraSource instead of the twin's), ``prompt`` (the
        caretaker's requests without a twin), ``raw_cameras`` (no rectification), ``calibrating`` (a
        servo calibration's session: the config's calibration file need not exist yet), ``gui`` (the
        twin's PyBullet window)."""
        path = Path(path) if path is not None else DEFAULT_CONFIG
        loaded = load_config(path)
        unknown = set(options) - {"clock", "cameras", "prompt", "raw_cameras", "calibrating", "gui"}
        if unknown:
            raise ConfigError(f"emulated backend: unknown option {sorted(unknown)[0]!r}")
        return cls(loaded.description, loaded.serial, loaded.emulator, can_table=loaded.can_table,
                   sim_table=loaded.sim_table, seed=seed, source=str(path), **options)

    @property
    def oracle(self):
        """The twin's ground truth (evaluation only); None without a twin."""
        return self._oracle

    def diagnostics(self) -> dict:
        """The driver's bus figures, the emulator's traffic and time scale, how well the twin kept up."""
        out = super().diagnostics()
        stats = self.emulator.stats
        out["emulator"] = {
            "clock": self.emulator_config.clock,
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

    # -- lifecycle: the emulator around the driver's own hooks -------------------------------------
    def _connect(self) -> None:
        try:
            self.emulator.start()
            if self.can_nodes is not None:
                self.can_nodes.start()
            self.bus.port_name = self.emulator.port
            ids = {s.dxl_id for s in self.emulator.chain}
            # Servos not (yet) at the config's ids (factory_fresh, before setup-motors): the twin has
            # nothing to play, and the driver's check below names the servos that do not answer.
            if self.twin is not None and {c.id for c in self.calibration.values()} <= ids:
                self.twin.attach(self.emulator)
                # Before every transaction (wheel reads too), the world is brought to now: what the
                # servos report is what the physics did, however loaded the host is.
                self.bus.before_io = self._world_to_now
            if isinstance(self.clock, HostClock):
                # On host time the emulator has answered once it has handled every byte sent: a reply
                # still incomplete then lost bytes on the wire, and is retried at once (not after the
                # allowance a busy host needs on the wall clock).
                self.bus.replies_done = self._replies_done
        except BaseException:
            self._stop_emulator()
            raise
        super()._connect()  # on failure it releases, which stops the emulator too

    def _release(self) -> None:
        try:
            super()._release()
        finally:
            self._stop_emulator()

    def _stop_emulator(self) -> None:
        try:
            if self.can_nodes is not None:
                self.can_nodes.stop()  # having heard what the driver sent last (its idle)
            path = self.emulator_config.final_state
            if path is not None and self.emulator.port:
                state = {str(i): s for i, s in self.emulator.snapshot().items()}
                for n in self.can_nodes.node_ids if self.can_nodes is not None else ():
                    node = self.can_nodes.node(n)
                    state[f"odrive {n}"] = {"axis_state": int(node.axis_state), "input_vel": node.input_vel,
                                            "vel": node.vel, "silent": node.silent}
                Path(path).write_text(json.dumps(state, indent=1))
        finally:
            try:
                if self.twin is not None:
                    self.twin.detach()
            finally:
                self.emulator.stop()
