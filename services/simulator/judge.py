"""The judge: Pick / Move / Place phases and the outcome of a trial, from simulator state only.

Input each tick is a :class:`SimState` snapshot (built by ``Workcell.sim_state``; tests build
them by hand). Rules (DESIGN section 4):

* **Pick**: the ball is held (touching both finger pads) and lifted clear of the table
  (bottom >= ``LIFT_CLEARANCE`` above the table top) and touching no support.
* **Move**: after Pick, the held ball is carried above the target area (centre within the
  target's inner radius, horizontally).
* **Place**: after Move, the ball is released (touching neither pad) and at rest (speed below
  ``REST_SPEED`` for ``REST_TIME``) inside the target area on the table -> outcome ``success``.
* **Dropped**: the ball comes to rest outside the target area while not held, after it was
  disturbed (picked, or moved off its start by more than ``DISTURB_DISTANCE``), or falls off the
  table -> outcome ``dropped``.
* **Timeout**: no outcome by the time limit -> outcome ``timeout``.

Every event carries the sim time (s) at which it was detected; the first outcome ends the trial.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from bivla import messages
from services.simulator.layout import BALL_RADIUS, TARGET_INNER_RADIUS

LIFT_CLEARANCE: Final = 0.01
REST_SPEED: Final = 0.01
REST_TIME: Final = 0.2
DISTURB_DISTANCE: Final = 0.03
FALLEN_Z: Final = -0.05


# The wire enums are the judge's: phases in the order they must happen, and outcomes (the
# judge gives success, dropped or timeout; stopped and fault come from the robot).
Phase = messages.Phase
Outcome = messages.Outcome


@dataclass(frozen=True)
class SimState:
    """What the judge reads each tick.

    ``ball_pos`` (3,) m and ``ball_vel`` (3,) m/s in the world frame (table top at z = 0);
    ``touch_left``/``touch_right``: the ball touches the follower's left/right finger pad;
    ``touch_support``: the ball touches the table or a target rim.
    """

    time: float
    ball_pos: NDArray[np.float64]
    ball_vel: NDArray[np.float64]
    touch_left: bool
    touch_right: bool
    touch_support: bool

    @property
    def held(self) -> bool:
        """Both finger pads touch the ball."""
        return self.touch_left and self.touch_right


@dataclass(frozen=True)
class Event:
    """A phase reached or an outcome, at sim ``time`` (s)."""

    time: float
    kind: Phase | Outcome

    @property
    def is_outcome(self) -> bool:
        """True for success / dropped / timeout."""
        return isinstance(self.kind, Outcome)


@dataclass
class Judge:
    """Scores one trial: the ball starts at ``start_xy`` and must end in the target at
    ``target_xy`` (m) within ``time_limit`` (s). Feed :meth:`update` every tick (or every few)."""

    target_xy: tuple[float, float]
    start_xy: tuple[float, float]
    time_limit: float
    target_radius: float = TARGET_INNER_RADIUS
    phases: list[Phase] = field(default_factory=list, init=False)
    outcome: Outcome | None = field(default=None, init=False)
    events: list[Event] = field(default_factory=list, init=False)
    _rest_since: float | None = field(default=None, init=False, repr=False)

    def update(self, state: SimState) -> list[Event]:
        """Advance with ``state``; the new events (possibly none) in order."""
        if self.outcome is not None:
            return []
        new: list[Event] = []
        self._update_rest(state)
        for phase in self._reached(state):
            self.phases.append(phase)
            new.append(Event(state.time, phase))
        outcome = self._outcome(state)
        if outcome is not None:
            self.outcome = outcome
            new.append(Event(state.time, outcome))
        self.events.extend(new)
        return new

    def _update_rest(self, state: SimState) -> None:
        if float(np.linalg.norm(state.ball_vel)) < REST_SPEED and not state.held:
            if self._rest_since is None:
                self._rest_since = state.time
        else:
            self._rest_since = None

    def _at_rest(self, state: SimState) -> bool:
        return self._rest_since is not None and state.time - self._rest_since >= REST_TIME - 1e-9

    def _in_target(self, state: SimState) -> bool:
        offset = state.ball_pos[:2] - np.asarray(self.target_xy)
        return float(np.linalg.norm(offset)) < self.target_radius

    def _reached(self, state: SimState) -> list[Phase]:
        lifted = state.ball_pos[2] - BALL_RADIUS >= LIFT_CLEARANCE and not state.touch_support
        released = not (state.touch_left or state.touch_right)
        reached: list[Phase] = []
        done = len(self.phases)
        if done == 0 and state.held and lifted:
            reached.append(Phase.PICK)
        elif done == 1 and state.held and self._in_target(state):
            reached.append(Phase.MOVE)
        elif done == 2 and self._in_target(state) and self._at_rest(state) and released:
            reached.append(Phase.PLACE)
        return reached

    def _outcome(self, state: SimState) -> Outcome | None:
        if Phase.PLACE in self.phases:
            return Outcome.SUCCESS
        if state.ball_pos[2] < FALLEN_Z:
            return Outcome.DROPPED
        moved = np.linalg.norm(state.ball_pos[:2] - np.asarray(self.start_xy)) > DISTURB_DISTANCE
        disturbed = bool(self.phases) or bool(moved)
        if disturbed and self._at_rest(state) and not self._in_target(state):
            return Outcome.DROPPED
        if state.time >= self.time_limit - 1e-9:
            return Outcome.TIMEOUT
        return None
