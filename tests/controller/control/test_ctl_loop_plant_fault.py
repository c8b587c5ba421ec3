"""A plant that fails (real arms: PlantFault after torque off) latches fault with its message;
the loop goes on ticking and the first reason stays."""

from __future__ import annotations

import numpy as np

from bivla.errors import PlantFault
from services.controller.control.config import ControllerConfig
from services.controller.control.controller import BilateralController
from services.controller.control.loop import BilateralLoop
from services.controller.control.modes import Mode
from services.controller.runtime.looptimer import LoopTimer


class FailingPlant:
    """Reads zeros; from tick ``fail_at`` on, every read raises."""

    def __init__(self, fail_at: int) -> None:
        self.fail_at, self.reads, self.writes = fail_at, 0, 0

    def read_angles(self) -> np.ndarray:
        self.reads += 1
        if self.reads > self.fail_at:
            raise PlantFault(f"bus lost at read {self.reads}")
        return np.zeros((2, 5))

    def write_currents(self, current: np.ndarray) -> None:
        self.writes += 1

    def advance(self) -> None: ...
    def halt(self) -> None: ...
    def resume(self) -> None: ...


def test_a_plant_fault_latches_fault_with_its_first_message() -> None:
    plant = FailingPlant(fail_at=3)
    controller = BilateralController(ControllerConfig(), np.zeros((2, 5)))
    loop = BilateralLoop(controller, plant, LoopTimer("lockstep"))
    loop.run(6)
    assert loop.tick_count == 6 and plant.writes == 3  # no command after a failed read
    assert controller.mode is Mode.FAULT
    assert controller.fault_reason == "bus lost at read 4"
