"""Which ball an episode went for: the first ball lifted clear of the table.

The judge follows only the ball to move (``ball``); in a scene with distractors (Three-ball: a
ball on the other source and one beyond the target) an episode that times out may have picked
the wrong ball, or none. This names it, from simulator state alone. The robot's episode looks
every judge update and reports it as ``first_lifted`` in its ``episode_ended`` event.
"""

from __future__ import annotations

from typing import Any, Protocol

from services.simulator.judge import LIFT_CLEARANCE
from services.simulator.layout import BALL_RADIUS


class Balls(Protocol):
    """What :class:`FirstLift` reads (a :class:`~services.simulator.workcell.Workcell`)."""

    def ball_names(self) -> tuple[str, ...]: ...
    def ball(self, name: str = "ball") -> Any: ...  # BallPose: ``pos`` (3,) m


class FirstLift:
    """Call :meth:`update` now and then (the robot: every judge update, 10 ms; a lift lasts
    seconds); :attr:`name` is then the first ball whose bottom rose ``LIFT_CLEARANCE`` (m)
    above the table top (z = 0), or ``None`` while none has."""

    def __init__(self, balls: Balls) -> None:
        self.balls, self.names = balls, balls.ball_names()
        self.name: str | None = None

    def update(self) -> None:
        if self.name is not None:
            return
        for name in self.names:
            if self.balls.ball(name).pos[2] - BALL_RADIUS >= LIFT_CLEARANCE:
                self.name = name
                return
