"""Scripted teleoperation episodes: operator -> leader -> bilateral loop -> follower -> judge.

One episode: reset the task's workcell for (condition, seed), plan the pick-and-place with the
workcell planner and a seeded human variation, hand the plan to the scripted operator (who only
pushes the leader), run the 1 kHz loop until the judge gives an outcome, and report per-phase
times, the outcome, the bilateral quality figures and the loop statistics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

from services.controller.control.config import ControllerConfig
from services.controller.control.controller import BilateralController
from services.controller.control.loop import BilateralLoop
from services.controller.control.modes import Mode
from services.controller.runtime.looptimer import (
    DEFAULT_SPIN_MARGIN,
    ClockMode,
    LoopStats,
    LoopTimer,
)
from services.controller.sim.operator import HandConfig, ScriptedOperator
from services.controller.sim.workcell_pair import WorkcellPair
from services.controller.teleop.quality import QualityMeter, QualityReport

JUDGE_EVERY: Final = 10
"""Ticks between judge updates (10 ms)."""
SETTLE_AFTER: Final = 1.5
"""Seconds the loop keeps running after the plan ends, for the ball to come to rest."""


@dataclass
class EpisodeResult:
    """What one scripted teleoperation produced."""

    task: str
    condition: str
    seed: int
    outcome: str
    phases: dict[str, float | None]
    fault: str | None
    quality: QualityReport
    loop: LoopStats
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    def as_dict(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "condition": self.condition,
            "seed": self.seed,
            "outcome": self.outcome,
            "phases": self.phases,
            "fault": self.fault,
            "quality": self.quality.as_dict(),
            "loop": self.loop.as_dict(),
        }


class _JudgeHook:
    """Every :data:`JUDGE_EVERY` ticks: contacts -> quality meter, state -> judge."""

    def __init__(self, plant: WorkcellPair, judge: Any, meter: QualityMeter) -> None:
        self.plant, self.judge, self.meter = plant, judge, meter

    def __call__(self, loop: BilateralLoop) -> None:
        if loop.tick_count % JUDGE_EVERY:
            return
        state = self.plant.workcell.sim_state()
        self.meter.contact = state.touch_left or state.touch_right
        self.meter.held = state.held
        self.judge.update(state)


@dataclass
class _Setup:
    """A reset workcell under bilateral control in ``teleop``, with the task's episode."""

    cell: Any
    episode: Any
    plant: WorkcellPair
    controller: BilateralController


def _setup(
    task_name: str,
    condition: str,
    seed: int,
    config: ControllerConfig | None,
    encoder_counts: int | None,
) -> _Setup:
    from services.simulator.tasks import make_task
    from services.simulator.workcell import Workcell

    task = make_task(task_name)
    cell = Workcell.for_layout(task.layout)
    episode = task.reset(cell, condition, seed)
    plant = WorkcellPair(cell, encoder_counts=encoder_counts)
    if config is None:
        config = ControllerConfig() if encoder_counts is None else ControllerConfig.for_encoders()
    controller = BilateralController(config, plant.read_angles())
    controller.set_mode(Mode.TELEOP)
    return _Setup(cell, episode, plant, controller)


def _phase_times(judge: Any) -> dict[str, float | None]:
    from services.simulator.judge import Phase

    times: dict[str, float | None] = {p.value: None for p in Phase}
    for event in judge.events:
        if isinstance(event.kind, Phase):
            times[event.kind.value] = event.time
    return times


def run_episode(
    task_name: str,
    condition: str,
    seed: int,
    clock: ClockMode | str = ClockMode.LOCKSTEP,
    config: ControllerConfig | None = None,
    hand: HandConfig | None = None,
    encoder_counts: int | None = None,
) -> EpisodeResult:
    """Run one scripted teleoperation of ``task_name``/``condition`` with ``seed``.

    ``encoder_counts`` quantises the simulated encoders (e.g. 4096) and, unless a ``config`` is
    given, selects :meth:`ControllerConfig.for_encoders`.
    """
    from services.simulator.judge import Judge
    from services.simulator.planner import Variation, plan_pick_place

    s = _setup(task_name, condition, seed, config, encoder_counts)
    ep = s.episode
    plan = plan_pick_place(ep.start_angles, ep.source_xy, ep.target_xy, Variation.human(seed))
    judge = Judge(ep.target_xy, ep.source_xy, ep.time_limit)
    meter = QualityMeter()
    hooks = [ScriptedOperator(plan, s.plant, hand, seed), meter, _JudgeHook(s.plant, judge, meter)]
    loop = BilateralLoop(s.controller, s.plant, LoopTimer(clock, capacity=30_000), hooks)
    end = min(ep.time_limit, plan.duration + SETTLE_AFTER)
    ticks = round(ep.time_limit / s.controller.config.dt) + 1
    stats = loop.run(ticks, until=lambda: judge.outcome is not None or loop.time >= end)
    outcome = judge.outcome.value if judge.outcome is not None else "timeout"
    s.cell.check()
    fault = s.controller.fault_reason
    return EpisodeResult(
        task_name, condition, seed, outcome, _phase_times(judge), fault, meter.report(), stats
    )


class _PlanCycler:
    """Tick hook for the loop benchmark: when a plan ends, plan the way back and go again."""

    def __init__(self, operator: ScriptedOperator, plans: list[Any]) -> None:
        self.operator, self.plans, self.index = operator, plans, 0

    def __call__(self, loop: BilateralLoop) -> None:
        op = self.operator
        if loop.time - op.start_time >= self.plans[self.index].duration + SETTLE_AFTER:
            self.index = (self.index + 1) % len(self.plans)
            op.plan, op.start_time = self.plans[self.index], loop.time


def bench_loop(
    seconds: float,
    clock: ClockMode | str = ClockMode.REALTIME,
    task_name: str = "two-target",
    condition: str = "up",
    seed: int = 0,
    spin_margin: float = DEFAULT_SPIN_MARGIN,
) -> tuple[LoopStats, str | None]:
    """Run continuous scripted teleoperation for ``seconds`` of control time.

    The operator carries the ball from source to target and back again, over and over, in one
    uninterrupted loop run. ``spin_margin`` (s) is the realtime timer's busy-wait before each
    deadline. Returns the loop statistics and the controller's fault reason.
    """
    from services.simulator.planner import Variation, plan_pick_place

    s = _setup(task_name, condition, seed, None, None)
    ep = s.episode
    plans = [
        plan_pick_place(ep.start_angles, ep.source_xy, ep.target_xy, Variation.human(seed)),
        plan_pick_place(ep.start_angles, ep.target_xy, ep.source_xy, Variation.human(seed + 1)),
    ]
    operator = ScriptedOperator(plans[0], s.plant, seed=seed)
    ticks = round(seconds / s.controller.config.dt)
    timer = LoopTimer(clock, capacity=ticks, spin_margin=spin_margin)
    hooks = [operator, _PlanCycler(operator, plans)]
    stats = BilateralLoop(s.controller, s.plant, timer, hooks).run(ticks)
    s.cell.check()
    return stats, s.controller.fault_reason
