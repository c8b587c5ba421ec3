"""One evaluation trial in this process: the real :class:`Robot` in ``lockstep``, no Zenoh.

The sequence is the one ``bivla run`` sends over the network (reset(task, condition, seed),
set_instruction, start("autonomous"), wait for the outcome), carried out by calling
``Robot.execute`` and ``Robot.tick`` from this thread, which is the robot's loop thread here.
Chunks come from :class:`LocalPolicyLink` (``Policy.predict`` directly) and the instruction
embedding from the checkpoint's text encoder, loaded in this process
(:mod:`services.evaluation.trials.instructions`). A
:class:`~services.evaluation.trials.recorder.TrialRecorder` is the robot's
:class:`~services.controller.robot.ports.Outputs`.

Times: sim seconds since the episode started unless said otherwise (``wall_s``: wall clock).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from bivla.errors import BivlaError, RequestError
from bivla.messages import ActionChunk, ControlAction, ControlRequest, Observation, RobotMode
from services.evaluation.errors import EvaluationError
from services.evaluation.trials.instructions import embed
from services.evaluation.trials.recorder import JOINT_EVERY, TrialRecorder, episode_summary
from services.evaluation.trials.results import TrialResult, TrialSpec

GRACE_S: Final = 5.0
"""Sim seconds past the time limit after which a trial that has not ended is stopped."""
TICK_S: Final = 0.001


class LocalPolicyLink:
    """A :class:`~services.controller.robot.ports.PolicyLink` calling ``Policy.predict`` in this
    process. Refused observations are counted (``errors``, ``last_error``) and re-raised as the
    :class:`~bivla.errors.BivlaError` they are, so the robot holds the follower as it would on
    a ``bad_request`` reply."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.errors = 0
        self.last_error = ""
        self.requests = 0

    def submit(
        self, observation: Observation, done: Callable[[ActionChunk | None, str | None], None]
    ) -> None:
        try:
            done(self.request(observation, 0.0), None)
        except BivlaError as exc:
            done(None, str(exc))

    def request(self, observation: Observation, timeout: float) -> ActionChunk:
        self.requests += 1
        try:
            return self.policy.predict(observation)
        except BivlaError as exc:
            self.errors += 1
            self.last_error = str(exc)
            raise


EXECUTOR_FIELDS: Final = ("requery_s", "ensemble", "ensemble_m", "latency_factor")
"""The robot's chunk-executor settings an evaluation reports (and may set)."""


def robot_settings(task: str, condition: str, executor: dict[str, Any] | None = None) -> Any:
    """The evaluation robot's :class:`RobotSettings`: ``lockstep``, ``task``/``condition``,
    seed 0, ``executor`` overrides on top of ``BIVLA_ROBOT_*`` and the defaults.

    Raises:
        EvaluationError: an executor field that does not exist or has a bad value.
    """
    from pydantic import ValidationError

    from services.controller.robot.settings import RobotSettings

    unknown = sorted(set(executor or {}) - set(EXECUTOR_FIELDS))
    if unknown:
        raise EvaluationError(f"unknown executor settings {unknown}; known: {EXECUTOR_FIELDS}")
    try:
        return RobotSettings(
            clock="lockstep", task=task, condition=condition, seed=0, **(executor or {})
        )
    except ValidationError as exc:
        raise EvaluationError(f"bad executor settings {executor}: {exc}") from exc


def executor_report(settings: Any) -> dict[str, Any]:
    """The executor fields of a :class:`RobotSettings`, for the report."""
    return {name: getattr(settings, name) for name in EXECUTOR_FIELDS}


class TrialRunner:
    """Runs trials of one task with one policy, reusing one robot (and its workcell).

    Args:
        policy: checkpoint folder, or a loaded policy (anything with ``predict(observation)
            -> ActionChunk`` and ``encoder``, e.g. the replay policy). task: task name.
        time_limit: sim seconds per trial (``None``: the task's own). device, threads,
            runtime: torch device, CPU threads and inference runtime (when loading a
            checkpoint). executor: chunk-executor settings for the robot
            (:class:`RobotSettings` field names, e.g. ``requery_s``).
    """

    def __init__(
        self,
        policy: str | Path | Any,
        task: str,
        time_limit: float | None = None,
        device: str = "cpu",
        threads: int = 1,
        executor: dict[str, Any] | None = None,
        runtime: str = "auto",
    ) -> None:
        from services.controller.robot.robot import Robot
        from services.policy.inference import Policy
        from services.simulator.tasks import make_task

        self.task = make_task(task)
        self.time_limit = time_limit
        loaded = isinstance(policy, str | Path)
        self.policy = Policy.load(policy, device, threads, runtime) if loaded else policy
        self.link = LocalPolicyLink(self.policy)
        self.recorder = TrialRecorder()
        first = self.task.conditions[0]
        settings = robot_settings(task, first, executor)
        self.robot = Robot(
            settings, self.recorder, self.link, self._frame_source, joints_every=JOINT_EVERY
        )

    def _frame_source(self, workcell: Any, task: str, settings: Any) -> Any:
        """Frames drawn only for the video and the observations (a trial without video draws
        one in ten; the policy sees the same pixels)."""
        from services.controller.sim.frames import FrameSource

        recorder = self.recorder
        return FrameSource(
            workcell, settings, recorder.frame, asynchronous=False, eager=recorder.wants_frame
        )

    def run(self, spec: TrialSpec) -> TrialResult:
        """Run one trial to its outcome; write its video when the spec names a file.

        Raises:
            EvaluationError: the robot refused the reset or the start.
        """
        begin, errors = time.perf_counter(), self.link.errors
        self.reset(spec)  # a lockstep robot settles a fixed number of ticks on reset
        self.recorder.begin(keep_frames=spec.video is not None)
        episode = self._command(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        self._tick_to_end()
        result = self._result(spec, episode or "", time.perf_counter() - begin, errors)
        if spec.video is not None and self.recorder.frames:
            from services.evaluation.media import write_trial_video

            caption = f"{self.task.name} {spec.condition} seed {spec.seed}: {spec.instruction!r}"
            result.video = str(write_trial_video(Path(spec.video), self.recorder.frames, caption))
        return result

    def observe_at(self, spec: TrialSpec, at_s: float) -> Observation:
        """The observation ``at_s`` sim s into ``spec``'s episode, the policy driving until
        then (``0``: the scene as reset, before the start); for probes of one moment. The
        episode is left running: reset or close next.

        Raises:
            EvaluationError: the robot refused the reset or the start, or the episode ended
                before ``at_s``.
        """
        self.reset(spec)
        if at_s <= 0:
            return self.robot.build_observation(0.0, 1)
        self.recorder.begin(keep_frames=False)
        self._command(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        workcell = self.robot.scene.workcell
        start = workcell.time
        while workcell.time - start < at_s - TICK_S / 2:
            if self.robot.episode is None:
                raise EvaluationError(
                    f"the episode ended {workcell.time - start:.2f} s in, before {at_s:g} s"
                )
            self.robot.tick()
        return self.robot.build_observation(round(workcell.time - start, 3), 1)

    def _result(self, spec: TrialSpec, episode: str, wall_s: float, errors: int) -> TrialResult:
        """The result of the episode that just ended, from the recorder and the scene."""
        summary = episode_summary(self.recorder.events, episode)
        ball_xy, inside = self._final_ball()
        return TrialResult(
            condition=spec.condition, seed=spec.seed, instruction=spec.instruction,
            outcome=summary["outcome"] or "unknown", phases=summary["phases"],
            duration_s=summary["duration_s"], wall_s=round(wall_s, 3),
            watchdog=summary["watchdog"], fault=summary["fault"],
            policy_errors=self.link.errors - errors, final_ball_xy=ball_xy, in_target_of=inside,
            joints=self.recorder.trajectory, first_lifted=summary["first_lifted"],
            runtime=getattr(getattr(self.policy, "runtime", None), "name", ""),
        )  # fmt: skip

    def reset(self, spec: TrialSpec) -> None:
        """Set up the scene of ``spec`` (settled) and give the robot its instruction."""
        request = ControlRequest(
            task=self.task.name,
            condition=spec.condition,
            seed=spec.seed,
            time_limit=self.time_limit,
        )
        try:
            self.robot.execute(ControlAction.RESET, request)
        except RequestError as exc:
            if exc.code != "fault":
                raise EvaluationError(f"the robot refused the reset: {exc}") from None
            # the previous trial ended in fault: release it, as `bivla run` does
            self.robot.execute(ControlAction.CLEAR_FAULT, ControlRequest())
            self._command(ControlAction.RESET, request)
        embedding, encoder = None, getattr(self.policy, "encoder", None)
        if encoder is not None:
            embedding = embed(encoder, spec.instruction)
        self._command(
            ControlAction.SET_INSTRUCTION,
            ControlRequest(text=spec.instruction, embedding=embedding, encoder=encoder),
        )

    def _command(self, action: ControlAction, request: ControlRequest) -> str | None:
        """Execute a control command on the robot; the episode id of its status after."""
        try:
            return self.robot.execute(action, request).episode
        except RequestError as exc:
            raise EvaluationError(f"the robot refused {action.value}: {exc}") from None

    def _tick_to_end(self) -> None:
        """Tick the episode to its end (stopped past the time limit and :data:`GRACE_S`)."""
        limit = self.robot.scene.info.time_limit + GRACE_S
        for _ in range(int(limit / TICK_S)):
            if self.robot.episode is None:
                return
            self.robot.tick()
        if self.robot.episode is not None:
            self.robot.execute(ControlAction.STOP, ControlRequest())

    def _final_ball(self) -> tuple[list[float], list[str]]:
        xy = self.robot.scene.workcell.sim_state().ball_pos[:2]
        return [round(float(v), 4) for v in xy], self.task.targets_holding(xy)

    def close(self) -> None:
        self.robot.close()
