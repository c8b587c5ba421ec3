"""The 1 kHz bilateral loop: read encoders -> observers + law -> currents -> one period passes.

The loop owns nothing but the order of things: the :class:`BilateralController` (pure logic),
an :class:`~services.controller.control.plant.ArmPair` and a :class:`LoopTimer`. Hooks run each tick
after the currents are written and before the period passes (the scripted operator applies its
hand torque there; a recorder samples the state). Nothing here imports zenoh.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from bivla.errors import PlantFault
from services.controller.control.controller import BilateralController
from services.controller.control.plant import ArmPair
from services.controller.runtime.loopthread import frozen_heap
from services.controller.runtime.looptimer import ClockMode, LoopStats, LoopTimer


class TickHook(Protocol):
    """Called once per tick with the loop (read ``loop.controller``, ``loop.tick_count``)."""

    def __call__(self, loop: BilateralLoop) -> None: ...


class BilateralLoop:
    """Runs ``controller`` on ``plant`` at the ``timer``'s pace.

    Args:
        controller: the bilateral controller (its ``config.dt`` is the period).
        plant: the arm pair.
        timer: paces the ticks (``realtime`` or ``lockstep``) and keeps their statistics.
        hooks: called every tick, in order, between writing currents and advancing.
    """

    def __init__(
        self,
        controller: BilateralController,
        plant: ArmPair,
        timer: LoopTimer,
        hooks: Sequence[TickHook] = (),
    ) -> None:
        self.controller = controller
        self.plant = plant
        self.timer = timer
        self.hooks = list(hooks)
        self.tick_count = 0

    @property
    def time(self) -> float:
        """Control time since the loop was created, s (ticks x period)."""
        return self.tick_count * self.controller.config.dt

    def tick(self) -> None:
        """One period: sensors -> controller -> currents -> hooks -> advance. A failing plant
        (it has stopped its arms) latches ``fault`` with its message."""
        try:
            current = self.controller.step(self.plant.read_angles())
            self.plant.write_currents(current)
        except PlantFault as exc:
            self.controller.fault(str(exc))
        for hook in self.hooks:
            hook(self)
        self.plant.advance()
        self.tick_count += 1

    def run(self, ticks: int, until: Callable[[], bool] | None = None) -> LoopStats:
        """Run up to ``ticks`` ticks paced by the timer; stop early once ``until()`` is true
        (checked after every tick). Returns the timer's statistics of this run.

        In ``realtime`` the objects alive at the start are moved out of the garbage collector's
        reach (``gc.freeze``) for the run, so a full collection never stalls a tick for ms.
        """
        timer = self.timer
        with frozen_heap(timer.mode is ClockMode.REALTIME):
            timer.start()
            for _ in range(ticks):
                timer.wait()
                self.tick()
                timer.done()
                if until is not None and until():
                    break
        return timer.stats(self.controller.config.dt)
