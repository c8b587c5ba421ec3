"""Scripted follower demo: the follower tracks the pick-and-place planner directly.

Not the bilateral controller: a joint PD + gravity compensation (MuJoCo ``qfrc_bias``) tracks
:func:`~services.simulator.planner.plan_pick_place`, torques go through the motor model, and the
judge scores the trial. It proves the physics supports every task by a real friction grasp.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from services.simulator.errors import SceneError
from services.simulator.judge import Event, Judge, Outcome, Phase
from services.simulator.planner import Variation, plan_pick_place
from services.simulator.tasks import make_task
from services.simulator.workcell import Arm, Workcell

KP: Final = np.array([60.0, 60.0, 60.0, 60.0, 150.0])
"""Proportional gains (N*m/rad; N/m for the gripper)."""
KD: Final = np.array([5.0, 5.0, 5.0, 5.0, 10.0])
"""Derivative gains (N*m*s/rad; N*s/m)."""
JUDGE_EVERY: Final = 10
"""Judge every this many physics steps (10 ms)."""
SETTLE_AFTER: Final = 1.0
"""Keep simulating this long (s) after the trajectory ends, for the ball to come to rest."""


def pd_gravity_torque(
    arm: Arm, angles: NDArray[np.float64], velocities: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(5,) torque (N*m; N) tracking ``angles``/``velocities`` (5,) with gravity compensation."""
    error = angles - arm.angles()
    rate_error = velocities - arm.velocities()
    return KP * error + KD * rate_error + arm.gravity_torque()


@dataclass
class TrialResult:
    """One scripted trial: judge events (sim time s) and the outcome."""

    task: str
    condition: str
    seed: int
    outcome: Outcome
    events: list[Event] = field(default_factory=list)

    @property
    def phases(self) -> dict[Phase, float | None]:
        """Sim time (s) at which each phase was reached, None if never."""
        times: dict[Phase, float | None] = dict.fromkeys(Phase)
        for event in self.events:
            if isinstance(event.kind, Phase):
                times[event.kind] = event.time
        return times


def run_trial(
    task_name: str,
    condition: str,
    seed: int,
    *,
    workcell: Workcell | None = None,
    variation: Variation | None = None,
    on_tick: Callable[[Workcell], None] | None = None,
) -> TrialResult:
    """Reset ``task_name`` for ``condition``/``seed`` and drive the follower through the plan
    until the judge gives an outcome. The judge's time limit is the task's, or the plan's end +
    :data:`SETTLE_AFTER` if sooner (after that nothing moves the ball any more). ``on_tick`` is
    called every :data:`JUDGE_EVERY` steps. Raises :class:`SceneError` on MuJoCo warnings/NaN."""
    task = make_task(task_name)
    cell = workcell or Workcell.for_layout(task.layout)
    if cell.layout != task.layout:
        raise SceneError(
            f"workcell has layout {cell.layout.name!r}, {task_name!r} needs {task.layout.name!r}"
        )
    episode = task.reset(cell, condition, seed)
    plan = plan_pick_place(episode.start_angles, episode.source_xy, episode.target_xy, variation)
    limit = min(episode.time_limit, plan.duration + SETTLE_AFTER)
    judge = Judge(target_xy=episode.target_xy, start_xy=episode.source_xy, time_limit=limit)
    while judge.outcome is None:
        for _ in range(JUDGE_EVERY):
            ref, rate = plan.sample(cell.time)
            cell.follower.set_torque(pd_gravity_torque(cell.follower, ref, rate))
            cell.leader.set_torque(
                pd_gravity_torque(cell.leader, episode.start_angles, np.zeros(5))
            )
            cell.step()
        judge.update(cell.sim_state())
        if on_tick is not None:
            on_tick(cell)
    cell.check()
    return TrialResult(task_name, condition, seed, judge.outcome, list(judge.events))
