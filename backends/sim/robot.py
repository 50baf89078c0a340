"""``SimRobot``: the robot_hal.Robot of the PyBullet simulation."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from backends.sim.config import DEFAULT_CONFIG, SimConfig, load_config
from backends.sim.devices import SimArm, SimClock, SimHead, SimWheels
from backends.sim.playground import SimOracle, SimPlayground
from backends.sim.world import FINGER_JOINTS, WHEEL_JOINTS, World
from robot_hal import Robot, RobotDescription


class SimRobot(Robot):
    """One simulated robot with its own PyBullet client (several can live in one process).

    Deterministic: the same seed and the same calls give the same joint trajectories and images.
    ``connect()`` builds the world with the joints at home and torque off; ``enable()`` holds them
    where they are (torque on, as real servos do); ``disable()`` leaves them limp.
    """

    backend: ClassVar[str] = "sim"
    default_config: ClassVar[Path | None] = DEFAULT_CONFIG

    def __init__(self, description: RobotDescription, config: SimConfig | None = None, *, seed: int = 0,
                 gui: bool = False, source: Path | None = None):
        self.description = description
        self.config = config if config is not None else SimConfig()
        self.source = source
        self.seed = seed
        self.world = World(description, self.config, seed=seed, gui=gui)
        clock = SimClock(self.world)
        super().__init__(clock, name=description.name)
        parts = (clock, self.lifecycle, self.counters)
        self.head = SimHead(description.specs("head"), *parts, self.world, description.camera.model())
        self.arm = SimArm(description.specs("arm"), *parts, self.world)
        self.base = SimWheels(description.specs("wheels"), *parts, self.world, description.deadman_s)
        clock.base = self.base
        self.playground = SimPlayground(self, description.regions)
        self._oracle = SimOracle(self)
        urdf = self.config.urdf
        self.urdf = urdf if urdf.is_absolute() else Path(__file__).resolve().parent / urdf

    def calibration_board(self, cols: int, rows: int, square: float):
        from backends.sim.calibration_board import CalibrationBoard  # imported only for a calibration

        return CalibrationBoard(self, cols, rows, square)

    @classmethod
    def from_config(cls, path: Path | None = None, *, seed: int = 0, gui: bool = False,
                    **options) -> SimRobot:
        """Build from a robot TOML (None: the repository's config/sim.toml). ``[robot]`` is the shared
        description, ``[sim]`` this backend's SimConfig."""
        if options:
            raise TypeError(f"SimRobot.from_config: unknown options {', '.join(sorted(options))}")
        loaded = load_config(path)
        return cls(loaded.description, loaded.sim, seed=seed, gui=gui, source=loaded.source)

    @property
    def oracle(self) -> SimOracle:
        """Ground truth for evaluation only (never for learning)."""
        return self._oracle

    # -- lifecycle hooks --------------------------------------------------------------------------
    def _connect(self) -> None:
        self.world.connect()
        self.reset_joints()

    def _enable(self) -> None:
        # connect() and reset put every joint at home: torque on holds it there.
        self._torque_on()

    def _disable(self) -> None:
        if not self.world.connected:
            return
        first: BaseException | None = None
        for part in (self.head, self.arm, self.base):
            try:
                part.torque_off()
            except BaseException as e:  # noqa: BLE001 - the other parts must still go limp, even on Ctrl-C
                first = first or e
        if first is not None:
            raise first

    def _close(self) -> None:
        self.world.close()

    # -- the world state a checkpoint keeps ---------------------------------------------------------
    def world_state(self) -> dict:
        """The whole world at this moment: the physics (every body's and joint's position, velocity
        and motor command), the caretaker's and the cameras' RNGs, simulated time and what the HAL
        devices remember of their last commands."""
        state = {"rng": self.world.rng.bit_generator.state, "camera_rng": self.head.sensors.rng.bit_generator.state,
                 "steps": self.world.steps, "clock_debt": self.clock._debt}
        if self.world.connected:
            state["physics"] = self.world.snapshot()
            state["servos"] = {group.group: {"effort": dict(group._effort), "goals": dict(group._goals)}
                               for group in (self.head, self.arm)}
            state["wheels"] = {"moving": self.base._moving, "last_command": self.base._last_command}
        return state

    def restart_world(self, state: dict) -> None:
        """Put the world in ``state``: a run that restores it after saving it and a new process that
        resumes from it go on with the same physics, figure for figure. Before connect only the
        numbers are taken (``run`` restores again once connected)."""
        physics = state.get("physics")
        if not isinstance(physics, dict):
            raise ValueError("world state: no physics table (a checkpoint of an older devlearn: start a new run)")
        servos = {group: {key: dict(state["servos"][group][key]) for key in ("effort", "goals")}
                  for group in (self.head.group, self.arm.group)}
        moving, last_command = bool(state["wheels"]["moving"]), state["wheels"]["last_command"]
        self.world.rng.bit_generator.state = state["rng"]
        self.head.sensors.rng.bit_generator.state = state["camera_rng"]
        self.world.steps = int(state["steps"])
        self.clock._debt = float(state["clock_debt"])
        if not self.world.connected:
            return
        self.world.restore(physics)
        for group in (self.head, self.arm):
            group._effort.clear()
            group._effort.update(servos[group.group]["effort"])
            group._goals.clear()
            group._goals.update(servos[group.group]["goals"])
        self.base._moving, self.base._last_command = moving, last_command

    # -- helpers for the playground ---------------------------------------------------------------
    def reset_joints(self) -> None:
        """Teleport every joint to home at rest; servo there if enabled, else limp."""
        for spec in self.head.specs.values():
            self.world.reset_joint(spec.name, spec.home)
        for name in SimArm.JOINTS:
            self.world.reset_joint(name, self.arm.specs[name].home)
        opening = self.arm.gripper_to_finger(self.arm.specs["gripper"].home)
        for finger in FINGER_JOINTS:
            self.world.reset_joint(finger, opening)
        # Wheels come to rest where they are: odometry keeps accumulating across resets.
        wheels = tuple(WHEEL_JOINTS.values())
        for urdf_name, (angle, _) in zip(wheels, self.world.joint_states(wheels), strict=True):
            self.world.reset_joint(urdf_name, angle)
        if self.lifecycle.state == "enabled":
            self._torque_on()
        else:
            self._disable()

    def _torque_on(self) -> None:
        """Servos hold the pose they are in (after a reset: home), wheels stopped."""
        self.head.torque_on()
        self.arm.torque_on()
        self.base.stop()
