"""The caretaker of the emulated robot, and its ground truth: backends/sim's playground and oracle,
played in the twin's world through the serial robot's own arm (its HAL, its bus, its touch sensing).

What a person does for the physical robot (backends/serial's OperatorPlayground prompts for it), the
twin does in its world: put a ball between the open fingers and hold it there while the gripper
closes on it (the close is the serial arm's, so the ball is held only if the emulated gripper's
present current says touch), scatter balls on the floor, take them away, carry the chassis back to
its start mark. It cannot move the servos (no caretaker can), so ``reset`` leaves the joints where
they are; the learner sends the robot home itself.
"""

from __future__ import annotations

from collections.abc import Mapping

from backends.emulated.twin.twin import DigitalTwin, TwinWorldView
from backends.sim.playground import SimOracle, SimPlayground
from robot_hal import Arm, Clock, DeviceFaultError, HalConnectionError, HalError, Region
from robot_hal.devices import Lifecycle

PLACE_TRIES = 3


class _CaretakersView:
    """What SimPlayground and SimOracle need of a robot: its world, arm, clock and lifecycle."""

    def __init__(self, twin: DigitalTwin, arm: Arm, clock: Clock, lifecycle: Lifecycle):
        self.world = TwinWorldView(twin)
        self.arm = arm
        self.clock = clock
        self.lifecycle = lifecycle

    def reset_joints(self) -> None:
        """A caretaker carries the robot back, but cannot turn its servos: the joints stay."""


class TwinPlayground(SimPlayground):
    """SimPlayground's caretaker, acting in the twin world on the serial robot."""

    def __init__(self, twin: DigitalTwin, arm: Arm, clock: Clock, lifecycle: Lifecycle,
                 regions: Mapping[str, Region]):
        super().__init__(_CaretakersView(twin, arm, clock, lifecycle), regions)
        self.twin = twin
        self.failed_placements = 0

    def place_in_gripper(self) -> None:
        """As the sim's caretaker, but a ball that slipped out of the closing fingers is offered again
        (up to PLACE_TRIES times), as a person would; the emulated touch is the judge each time."""
        for attempt in range(PLACE_TRIES):
            try:
                return super().place_in_gripper()
            except (DeviceFaultError, HalConnectionError):
                raise  # a fault of the robot, not a ball that slipped
            except HalError:
                self.failed_placements += 1
                if attempt == PLACE_TRIES - 1:
                    raise


class TwinOracle(SimOracle):
    """Ground truth of the twin world in the robot base frame. EVALUATION ONLY."""

    def __init__(self, twin: DigitalTwin, arm: Arm, clock: Clock, lifecycle: Lifecycle):
        super().__init__(_CaretakersView(twin, arm, clock, lifecycle))
