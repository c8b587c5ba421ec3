"""A loaded scene: workcell + task episode + plant + controller + loop, ready for an episode."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from services.controller.control.config import ControllerConfig
from services.controller.control.controller import BilateralController
from services.controller.control.loop import BilateralLoop
from services.controller.control.plant import ArmPair
from services.controller.runtime.looptimer import LoopTimer
from services.controller.sim.workcell_pair import WorkcellPair

PlantFactory = Callable[[Any], ArmPair]
"""workcell -> the arm pair a scene drives (default: the workcell's own simulated arms)."""


@dataclass
class Scene:
    """Everything that belongs to one reset (task, condition, seed).

    Attributes:
        task: the simulator's task object. info: what ``task.reset`` returned (source/target
            spots, start pose, time limit, instruction).
        workcell, plant, controller, loop: the simulation under 1 kHz bilateral control.
        used: an episode already ran in this scene (a new reset is needed for the next).
    """

    task: Any
    info: Any
    workcell: Any
    plant: ArmPair
    controller: BilateralController
    loop: BilateralLoop
    used: bool = False


def load_scene(
    task_name: str,
    condition: str,
    seed: int,
    timer: LoopTimer,
    previous: Scene | None = None,
    config: ControllerConfig | None = None,
    plant_factory: PlantFactory | None = None,
) -> Scene:
    """Build (or reuse, when the layout is the same) the workcell and reset it for
    ``condition`` and ``seed``; both arms start at rest at the task's start pose in ``hold``.

    Raises:
        services.simulator.errors.UnknownTaskError / ValueError: unknown task or condition.
    """
    from services.simulator.tasks import make_task
    from services.simulator.workcell import Workcell

    task = make_task(task_name)
    if previous is not None and previous.task.layout == task.layout:
        workcell = previous.workcell
    else:
        workcell = Workcell.for_layout(task.layout)
    info = task.reset(workcell, condition, seed)
    plant = WorkcellPair(workcell) if plant_factory is None else plant_factory(workcell)
    controller = BilateralController(config or ControllerConfig(), plant.read_angles())
    loop = BilateralLoop(controller, plant, timer)
    return Scene(task, info, workcell, plant, controller, loop)
