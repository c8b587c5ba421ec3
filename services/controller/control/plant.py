"""What the control loop drives: a leader/follower pair behind a small interface.

:class:`ArmPair` is all the loop needs (encoder angles in, currents out, advance one period), so
a real pair of arms can replace the simulation. The simulated pair,
:class:`~services.controller.sim.workcell_pair.WorkcellPair`, adapts the MuJoCo workcell.
"""

from __future__ import annotations

from typing import Protocol

from services.controller.control.filters import FloatArray


class ArmPair(Protocol):
    """A leader/follower pair; arrays ``(2, 5)``, leader row 0 (rad or m; A). Real arms raise
    :class:`~bivla.errors.PlantFault` from ``read_angles``/``write_currents`` when they fail
    (the loop latches ``fault``); ``services.arms`` has the Dynamixel pair."""

    def read_angles(self) -> FloatArray:
        """Encoder angles now, ``(2, 5)``."""
        ...

    def write_currents(self, current: FloatArray) -> None:
        """Command motor currents ``(2, 5)`` A, held until the next call."""
        ...

    def advance(self) -> None:
        """Let one control period pass (a simulator steps; real hardware does nothing)."""
        ...

    def halt(self) -> None:
        """E-stop: stop driving the arms at once (real arms: torque off)."""
        ...

    def resume(self) -> None:
        """Drive the arms again after :meth:`halt` (clear fault); raises
        :class:`~bivla.errors.PlantFault` when they cannot be."""
        ...
