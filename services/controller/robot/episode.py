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

from bivla.messages import ActionChunk, Observation, Outcome, Phase, fit_text
from services.controller.control.modes import Mode
from services.controller.errors import ChunkRefused
from services.controller.robot.executor import ChunkExecutor
from services.controller.sim.operator import ScriptedOperator
from services.controller.sim.scene import Scene

JUDGE_EVERY: Final = 10
"""Ticks between judge updates (10 ms)."""
RETRY_AFTER_FAILURE: Final = 0.5
"""Episode seconds between chunk requests after a failed one."""
MAX_CAUSE: Final = 1000
"""Characters of a hold's cause kept from the policy link's error text."""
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
    reason: str = ""
    """Why the episode ends with ``outcome`` ("" when the outcome says it all)."""
    watchdog: str | None = None
    """Why the follower holds (a watchdog event), when newly known."""
    new_hold: bool = False
    """``watchdog`` starts a hold (else: a new cause of the same hold)."""


class Episode:
    """Common part: the judge, run every :data:`JUDGE_EVERY` ticks on episode time."""

    def __init__(self, scene: Scene, info: EpisodeInfo) -> None:
        from services.simulator.judge import Judge
        from services.simulator.lifts import FirstLift

        self.scene, self.info = scene, info
        ep = scene.info
        self.judge = Judge(ep.target_xy, ep.source_xy, ep.time_limit)
        self.lift = FirstLift(scene.workcell)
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
        self.lift.update()
        for event in self.judge.update(state):
            if event.is_outcome:
                progress.outcome = event.kind
            else:
                self.phase = event.kind
                progress.phases.append((self.phase, event.time))
        if progress.outcome is None and self.now() >= self.deadline():
            progress.outcome = Outcome.TIMEOUT
        if progress.outcome is Outcome.TIMEOUT:  # the judge's time limit, or the deadline
            progress.reason = self.timeout_reason()

    def deadline(self) -> float:
        return self.time_limit

    def timeout_reason(self) -> str:
        """The ``episode_ended`` reason of a timeout ("": the outcome says it all)."""
        return ""

    def close(self) -> None:
        """Undo what the episode attached to the loop."""

    def stats(self) -> dict[str, float | int | str]:
        """Scalar figures for the episode-ended event: where the ball ended, ``ball_x`` and
        ``ball_y`` (m, world frame), ``ball_in``, the condition whose target holds it
        (comma-separated if several, "" if none), and ``first_lifted``, the first ball lifted
        clear of the table (``ball``, a distractor's name; "" if none:
        :mod:`services.simulator.lifts`)."""
        xy = self.scene.workcell.sim_state().ball_pos[:2]
        return {
            "ball_x": round(float(xy[0]), 4),
            "ball_y": round(float(xy[1]), 4),
            "ball_in": ",".join(self.scene.task.targets_holding(xy)),
            "first_lifted": self.lift.name or "",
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
    and whenever the executor is stale or the policy gave no usable chunk (the watchdog).

    Each hold with a cause is reported once (``Progress.watchdog``), and again whenever the
    policy link brings a different error while it lasts; a hold longer than
    ``hold_timeout_s`` ends the episode (``fault``, with the cause)."""

    def __init__(
        self,
        scene: Scene,
        info: EpisodeInfo,
        executor: ChunkExecutor,
        build: ObservationBuilder,
        stale_timeout_s: float,
        retry_s: float = RETRY_AFTER_FAILURE,
        hold_timeout_s: float | None = None,
    ) -> None:
        """``hold_timeout_s``: a hold longer than this (episode s) ends the episode with
        outcome ``fault`` and the hold's cause (``None``: holds never end it)."""
        super().__init__(scene, info)
        self.executor = executor
        self.build = build
        self.stale_timeout_s = stale_timeout_s
        self.hold_timeout_s = hold_timeout_s
        self._held_since: float | None = None
        """Episode time the present hold began (``None``: following the chunks)."""
        self.retry_s = retry_s
        self.requests = 0
        self.failures = 0
        self.refused = 0
        self._failure: str | None = None
        """Why the last request gave no usable chunk (until one does)."""
        self._retry_at = 0.0
        self.watchdog_holds = 0
        self.hold_cause = ""
        """Why the follower held last (empty: it never did)."""
        self._reported: str | None = None
        """The cause of the present hold last reported (``None``: none yet, or following)."""
        self._report_due = False
        self.round_trips_ms: list[float] = []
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

    def receive(
        self,
        chunk: ActionChunk | None,
        round_trip_ms: float | None = None,
        error: str | None = None,
    ) -> None:
        """A chunk arrived ``round_trip_ms`` after its request was sent, or (``None``) the
        request failed with ``error``. A failed request or a chunk the executor refuses
        holds the follower at once, with that cause; the next request goes a little later."""
        if chunk is None:
            self._fail(f"the policy request failed: {error or 'no reason given'}")
            return
        try:
            self.executor.add_chunk(chunk.time, chunk.dt, chunk.actions, now=self.now())
        except ChunkRefused as exc:
            self.refused += 1
            self._fail(f"refused the policy's chunk: {exc}")
            return
        if round_trip_ms is not None:
            self.round_trips_ms.append(round_trip_ms)
        self._failure = None

    def timeout_reason(self) -> str:
        """Empty unless the follower held: then why it held (last)."""
        if not self.watchdog_holds:
            return ""
        limit = f"the time limit ({self.deadline():g} s) ran out"
        if self._reported is not None:
            return f"{limit} while the follower held: {self.hold_cause}"
        holds = f"{self.watchdog_holds} watchdog hold{'s' if self.watchdog_holds > 1 else ''}"
        return f"{limit} after {holds}; the last: {self.hold_cause}"

    def _fail(self, cause: str) -> None:
        cause = fit_text(cause, MAX_CAUSE)  # a peer's text: it goes into every event after
        self.executor.request_failed()
        self.failures += 1
        self._report_due = self._report_due or cause != self._reported
        self._failure = cause
        self._retry_at = self.now() + self.retry_s

    def before_tick(self, progress: Progress) -> None:
        now, controller = self.now(), self.scene.controller
        reference = self.executor.reference(now)
        cause = self._hold_cause(now)
        if reference is None or cause is not None:
            self._hold(now, cause, progress)
            self._end_long_hold(now, progress)
            return
        self._reported, self._held_since = None, None
        if controller.mode is Mode.HOLD:
            controller.set_mode(Mode.AUTONOMOUS)  # first chunk, or fresh chunks again
        if controller.mode is Mode.AUTONOMOUS:
            controller.set_leader_state(reference)

    def _hold_cause(self, now: float) -> str | None:
        """Why the follower must hold at ``now``; ``None``: it may follow the chunks (or
        wait, within the stale timeout, for the first one)."""
        if self._failure is not None:
            return self._failure
        if self.executor.chunks_received == 0:
            if now > self.stale_timeout_s:
                return f"no action chunk within {self.stale_timeout_s:g} s of the start"
            return None
        if self.executor.is_stale(now):
            return self.executor.stale_reason(now)
        return None

    def _end_long_hold(self, now: float, progress: Progress) -> None:
        """Past ``hold_timeout_s`` of holding: the episode ends, ``fault``, with the cause."""
        if self._held_since is None:
            self._held_since = now
        limit = self.hold_timeout_s
        if limit is None or now - self._held_since <= limit:
            return
        cause = self._reported or "no action chunk yet"
        progress.outcome = Outcome.FAULT
        progress.reason = f"the follower held for more than {limit:g} s (hold_timeout_s): {cause}"

    def _hold(self, now: float, cause: str | None, progress: Progress) -> None:
        """Hold the follower; report ``cause`` when this hold has not yet, or a new error of
        the policy link came."""
        controller = self.scene.controller
        if controller.mode is Mode.AUTONOMOUS:
            controller.set_mode(Mode.HOLD)
        if cause is None or (self._reported is not None and not self._report_due):
            return
        if self._reported is None:
            self.watchdog_holds += 1
            progress.new_hold = True
        self._reported, self._report_due, self.hold_cause = cause, False, cause
        progress.watchdog = f"{cause} (t={now:.3f} s): holding the follower"
