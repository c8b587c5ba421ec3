"""A running episode: who drives the leader (scripted operator or chunk executor) and the judge.

Pure logic over the simulator objects; no zenoh. Times: ``now`` is the episode time, s since the
episode started (sim time minus the start time).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from bivla.messages import ActionChunk, Observation, Outcome, Phase
from services.controller.executor import ChunkExecutor
from services.controller.modes import Mode
from services.controller.operator import ScriptedOperator
from services.controller.scene import Scene

JUDGE_EVERY: Final = 10
"""Ticks between judge updates (10 ms)."""
RETRY_AFTER_FAILURE: Final = 0.5
"""Episode seconds between chunk requests after a failed one."""
SETTLE_AFTER: Final = 1.5
"""Seconds a teleoperation continues after the operator's plan ends (ball comes to rest)."""


@dataclass
class EpisodeInfo:
    """Identity of an episode, as announced in its ``episode_started`` event."""

    id: str
    mode: Mode
    task: str
    condition: str
    seed: int
    instruction: str
    start_time: float  # sim time at start, s

    def detail(self) -> dict[str, str | int | float | bool]:
        return {
            "task": self.task,
            "condition": self.condition,
            "seed": self.seed,
            "instruction": self.instruction,
            "mode": self.mode.value,
        }


@dataclass
class Progress:
    """What a tick of the episode produced: phases reached, an outcome, watchdog notes."""

    phases: list[tuple[Phase, float]] = field(default_factory=list)
    outcome: Outcome | None = None
    watchdog: str | None = None


class Episode:
    """Common part: the judge, run every :data:`JUDGE_EVERY` ticks on episode time."""

    def __init__(self, scene: Scene, info: EpisodeInfo) -> None:
        from services.simulator.judge import Judge

        self.scene, self.info = scene, info
        ep = scene.info
        self.judge = Judge(ep.target_xy, ep.source_xy, ep.time_limit)
        self.time_limit = float(ep.time_limit)
        self.phase: Phase | None = None
        self._ticks = 0

    def now(self) -> float:
        return self.scene.workcell.time - self.info.start_time

    def before_tick(self, progress: Progress) -> None:
        """Set the leader side for the coming tick (overridden by the drivers)."""

    def after_tick(self, progress: Progress) -> None:
        self._ticks += 1
        if self._ticks % JUDGE_EVERY:
            return
        state = self.scene.workcell.sim_state()
        state = dataclasses.replace(state, time=state.time - self.info.start_time)
        for event in self.judge.update(state):
            if event.is_outcome:
                progress.outcome = event.kind
            else:
                self.phase = event.kind
                progress.phases.append((self.phase, event.time))
        if progress.outcome is None and self.now() >= self.deadline():
            progress.outcome = Outcome.TIMEOUT

    def deadline(self) -> float:
        return self.time_limit

    def close(self) -> None:
        """Undo what the episode attached to the loop."""

    def stats(self) -> dict[str, float | int | str]:
        """Scalar figures for the episode-ended event: where the ball ended, ``ball_x`` and
        ``ball_y`` (m, world frame), and ``ball_in``, the condition whose target holds it
        (comma-separated if several, "" if none)."""
        xy = self.scene.workcell.sim_state().ball_pos[:2]
        return {
            "ball_x": round(float(xy[0]), 4),
            "ball_y": round(float(xy[1]), 4),
            "ball_in": ",".join(self.scene.task.targets_holding(xy)),
        }


class TeleopEpisode(Episode):
    """The scripted operator pushes the leader along the planner's pick-and-place."""

    def __init__(self, scene: Scene, info: EpisodeInfo) -> None:
        from services.simulator.planner import Variation, plan_pick_place

        super().__init__(scene, info)
        ep = scene.info
        self.plan = plan_pick_place(
            ep.start_angles, ep.source_xy, ep.target_xy, Variation.human(info.seed)
        )
        self.operator = ScriptedOperator(
            self.plan, scene.plant, seed=info.seed, start_time=scene.loop.time
        )
        scene.loop.hooks.append(self.operator)
        scene.controller.set_mode(Mode.TELEOP)

    def deadline(self) -> float:
        return min(self.time_limit, self.plan.duration + SETTLE_AFTER)

    def close(self) -> None:
        if self.operator in self.scene.loop.hooks:
            self.scene.loop.hooks.remove(self.operator)
        self.scene.plant.apply_hand(np.zeros(5))


ObservationBuilder = Callable[[float, int], Observation]
"""``build(now, seq) -> Observation`` of the present state."""


class AutonomousEpisode(Episode):
    """The chunk executor stands in for the leader; the follower holds until the first chunk
    and whenever the executor is stale (the watchdog)."""

    def __init__(
        self,
        scene: Scene,
        info: EpisodeInfo,
        executor: ChunkExecutor,
        build: ObservationBuilder,
        stale_timeout_s: float,
        retry_s: float = RETRY_AFTER_FAILURE,
    ) -> None:
        super().__init__(scene, info)
        self.executor = executor
        self.build = build
        self.stale_timeout_s = stale_timeout_s
        self.retry_s = retry_s
        self.requests = 0
        self.failures = 0
        self._failed = False
        self._retry_at = 0.0
        self.watchdog_holds = 0
        self.round_trips_ms: list[float] = []
        self._stale_reported = False
        executor.reset()

    def stats(self) -> dict[str, float | int | str]:
        """The ball (see :meth:`Episode.stats`), chunks received, their round trip (median,
        p99, ms; wall clock) and watchdog holds."""
        rtt = np.asarray(self.round_trips_ms)
        figures: dict[str, float | int | str] = {
            **super().stats(),
            "chunks": len(rtt),
            "failed_requests": self.failures,
            "watchdog_holds": self.watchdog_holds,
        }
        if len(rtt):
            figures["chunk_rtt_median_ms"] = round(float(np.median(rtt)), 2)
            figures["chunk_rtt_p99_ms"] = round(float(np.percentile(rtt, 99)), 2)
        return figures

    def want_request(self) -> Observation | None:
        """The observation to send now, or ``None`` when no chunk is due."""
        now = self.now()
        if now < self._retry_at or not self.executor.needs_request(now):
            return None
        self.executor.mark_requested(now)
        self.requests += 1
        return self.build(now, self.requests)

    def receive(self, chunk: ActionChunk | None, round_trip_ms: float | None = None) -> None:
        """A chunk arrived (``None``: the request failed; try again) ``round_trip_ms`` after
        its request was sent."""
        if chunk is not None and round_trip_ms is not None:
            self.round_trips_ms.append(round_trip_ms)
        if chunk is None:
            # No chunk means no policy to follow: hold at once, retry a little later.
            self.executor.request_failed()
            self.failures += 1
            self._failed = True
            self._retry_at = self.now() + self.retry_s
            return
        self._failed = False
        self.executor.add_chunk(chunk.time, chunk.dt, chunk.actions, now=self.now())

    def before_tick(self, progress: Progress) -> None:
        now, controller = self.now(), self.scene.controller
        reference = self.executor.reference(now)
        starved = self.executor.chunks_received == 0 and now > self.stale_timeout_s
        stale = starved or self._failed or self.executor.is_stale(now)
        if reference is None or stale:
            if controller.mode is Mode.AUTONOMOUS:
                controller.set_mode(Mode.HOLD)
            if stale and not self._stale_reported:
                self._stale_reported = True
                self.watchdog_holds += 1
                if self._failed:
                    why = "the policy request failed"
                elif starved:
                    why = f"no action chunk within {self.stale_timeout_s:g} s of the start"
                else:
                    why = self.executor.stale_reason(now)
                progress.watchdog = f"{why} (t={now:.3f} s): holding the follower"
            return
        self._stale_reported = False
        if controller.mode is Mode.HOLD:
            controller.set_mode(Mode.AUTONOMOUS)  # first chunk, or fresh chunks again
        if controller.mode is Mode.AUTONOMOUS:
            controller.set_leader_reference(reference[0], reference[1], reference[2])
