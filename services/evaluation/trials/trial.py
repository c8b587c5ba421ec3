"""One evaluation trial in this process: the real :class:`Robot` in ``lockstep``, no Zenoh.

The sequence is the one ``bivla run`` sends over the network (reset(task, condition, seed),
set_instruction, start("autonomous"), wait for the outcome), carried out by calling
``Robot.execute`` and ``Robot.tick`` from this thread, which is the robot's loop thread here.
Chunks come from :class:`LocalPolicyLink` (``Policy.predict`` directly) and the instruction
embedding from the checkpoint's text encoder, loaded in this process. :class:`TrialRecorder`
is the robot's :class:`~services.controller.robot.ports.Outputs`: it keeps the events (phases,
outcome), joint angles downsampled for plots, and the frames of the trials chosen for video.

Times: sim seconds since the episode started unless said otherwise (``wall_s``: wall clock).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from bivla.errors import BivlaError, RequestError
from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlRequest,
    Event,
    EventKind,
    Frame,
    JointSample,
    Observation,
    Outcome,
    RobotMode,
)
from services.evaluation.trials.lifts import FirstLift

JOINT_EVERY: Final = 50
"""Keep one joint sample in this many (1 kHz -> 20 Hz) for the plots."""
VIDEO_EVERY: Final = 4
"""Keep one camera frame in this many (100 Hz -> 25 fps) for the videos."""
GRACE_S: Final = 5.0
"""Sim seconds past the time limit after which a trial that has not ended is stopped."""
TICK_S: Final = 0.001


class EvaluationError(BivlaError):
    """An evaluation could not run (bad job, robot refused a command, worker failed)."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial: the scene (``condition``, ``seed``), the instruction given, and where to
    write its video (``None``: no video)."""

    condition: str
    seed: int
    instruction: str
    video: str | None = None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialSpec:
        return cls(
            str(data["condition"]), int(data["seed"]), str(data["instruction"]), data.get("video")
        )


def deal(specs: Sequence[TrialSpec], count: int) -> list[list[TrialSpec]]:
    """Split ``specs`` round robin over at most ``count`` non-empty lists."""
    count = max(1, min(count, len(specs)))
    return [list(specs[i::count]) for i in range(count)]


@dataclass
class Trajectory:
    """Joint angles (rad; m for the gripper) at ``t`` (s): ``follower`` and ``leader`` (T, 5)."""

    t: list[float] = field(default_factory=list)
    follower: list[list[float]] = field(default_factory=list)
    leader: list[list[float]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "follower": self.follower, "leader": self.leader}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Trajectory:
        return cls(list(data["t"]), list(data["follower"]), list(data["leader"]))


@dataclass
class TrialResult:
    """What one trial gave.

    Attributes:
        condition, seed, instruction: the trial's spec. outcome: ``success``, ``dropped``,
            ``timeout``, ``fault`` or ``stopped``. phases: phase -> time reached, s.
        duration_s: episode length, sim s. wall_s: wall time of the trial, s.
        watchdog: watchdog reasons, in order. fault: the fault reason ("" if none).
        policy_errors: chunk requests the policy refused. final_ball_xy: where the ball to
            move lay at the end, m. in_target_of: conditions whose target holds it then.
        video: the mp4 written, or ``None``. joints: downsampled joint angles (plots).
        runtime: the inference runtime that answered its chunks (``openvino``, ``torch``; ""
            for a policy without one, e.g. the replay policy). first_lifted: the first ball
            lifted clear of the table (``ball``, a distractor's name) or ``None``.
    """

    condition: str
    seed: int
    instruction: str
    outcome: str
    phases: dict[str, float]
    duration_s: float
    wall_s: float
    watchdog: list[str] = field(default_factory=list)
    fault: str = ""
    policy_errors: int = 0
    final_ball_xy: list[float] = field(default_factory=list)
    in_target_of: list[str] = field(default_factory=list)
    video: str | None = None
    joints: Trajectory | None = None
    runtime: str = ""
    first_lifted: str | None = None

    def to_json(self, with_joints: bool = False) -> dict[str, Any]:
        data = {k: v for k, v in dataclasses.asdict(self).items() if k != "joints"}
        if with_joints and self.joints is not None:
            data["joints"] = self.joints.to_json()
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialResult:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in names and k != "joints"}
        joints = data.get("joints")
        return cls(**values, joints=Trajectory.from_json(joints) if joints else None)


class TrialRecorder:
    """The robot's outputs during evaluation: events, 20 Hz joints, frames for one video."""

    def __init__(self, joint_every: int = JOINT_EVERY, video_every: int = VIDEO_EVERY) -> None:
        self.joint_every = joint_every
        self.video_every = video_every
        self.events: list[Event] = []
        self.trajectory = Trajectory()
        self.frames: list[Frame] = []
        self.keep_frames = False
        self._start: float | None = None

    def begin(self, keep_frames: bool) -> None:
        """Forget the previous trial; keep camera frames this time when ``keep_frames``."""
        self.events, self.trajectory, self.frames = [], Trajectory(), []
        self.keep_frames, self._start = keep_frames, None

    def joints(self, sample: JointSample) -> None:
        if sample.episode is None or sample.seq % self.joint_every:
            return
        if self._start is None:
            self._start = sample.time
        self.trajectory.t.append(round(sample.time - self._start, 4))
        self.trajectory.follower.append([round(float(v), 5) for v in sample.follower[0]])
        self.trajectory.leader.append([round(float(v), 5) for v in sample.leader[0]])

    def wants_frame(self, seq: int) -> bool:
        """Whether camera frame ``seq`` goes into this trial's video (the frame source draws
        the others only when an observation needs them)."""
        return self.keep_frames and seq % self.video_every == 0

    def frame(self, frame: Frame) -> None:
        if frame.episode is not None and self.wants_frame(frame.seq):
            self.frames.append(frame)

    def event(self, event: Event) -> None:
        self.events.append(event)


def episode_summary(events: list[Event], episode: str) -> dict[str, Any]:
    """Phases (s after the start), outcome, duration, watchdog and fault reasons of
    ``episode`` from the robot's events (as :class:`bivla.robot_client.RobotClient` reads them)."""
    start, summary = (
        0.0,
        {"phases": {}, "outcome": None, "duration_s": 0.0, "watchdog": [], "fault": ""},
    )
    for event in events:
        if event.episode != episode:
            continue
        if event.kind is EventKind.EPISODE_STARTED:
            start = event.time
        elif event.kind is EventKind.PHASE and event.phase is not None:
            summary["phases"][event.phase.value] = round(event.time - start, 3)
        elif event.kind is EventKind.WATCHDOG:
            summary["watchdog"].append(event.reason)
        elif event.kind is EventKind.FAULT:
            summary["fault"] = event.reason
        elif event.kind is EventKind.EPISODE_ENDED:
            summary["outcome"] = event.outcome.value if event.outcome else "unknown"
            summary["duration_s"] = float(event.detail.get("duration", 0.0))
            if event.outcome is Outcome.FAULT and not summary["fault"]:
                summary["fault"] = event.reason  # e.g. a hold past hold_timeout_s
    return summary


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


_ENCODERS: dict[str, Any] = {}
"""Text encoders loaded in this process, by name (loading one takes seconds)."""
_EMBEDDINGS: dict[tuple[str, str], np.ndarray] = {}
"""(encoder, text) -> embedding, resolved once per process."""
_ENCODERS_LOCK = threading.Lock()


def embed(encoder: str, text: str) -> np.ndarray:
    """The ``(D,)`` float32 embedding of ``text`` by ``encoder``, as the language service gives:
    from the embeddings stored on disk (:mod:`services.language.stored`) when known there, so a
    worker loads the encoder only for a new instruction.

    Raises:
        services.language.errors.MissingWeightsError / UnknownEncoderError: no such encoder
            or no weights for it on this machine.
    """
    from services.language.stored import embed_stored

    with _ENCODERS_LOCK:  # trial slots share them (services.evaluation.trials.batch)
        if (encoder, text) not in _EMBEDDINGS:
            vector = embed_stored(encoder, [text], lambda: _encoder(encoder))[0].copy()
            vector.flags.writeable = False  # shared by every trial of this process
            _EMBEDDINGS[encoder, text] = vector
        return _EMBEDDINGS[encoder, text]


def _encoder(name: str) -> Any:
    if name not in _ENCODERS:
        from services.language.encoders import create_encoder

        _ENCODERS[name] = create_encoder(name)
    return _ENCODERS[name]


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
        lifted = self._tick_to_end()
        result = self._result(spec, episode or "", time.perf_counter() - begin, errors)
        result.first_lifted = lifted
        if spec.video is not None and self.recorder.frames:
            from services.evaluation.media import write_trial_video

            caption = f"{self.task.name} {spec.condition} seed {spec.seed}: {spec.instruction!r}"
            result.video = str(write_trial_video(Path(spec.video), self.recorder.frames, caption))
        return result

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
            joints=self.recorder.trajectory,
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

    def _tick_to_end(self) -> str | None:
        """Tick the episode to its end; the first ball lifted (:mod:`.lifts`), if any."""
        limit = self.robot.scene.info.time_limit + GRACE_S
        lift = FirstLift(self.robot.scene.workcell)
        for tick in range(int(limit / TICK_S)):
            if self.robot.episode is None:
                return lift.name
            self.robot.tick()
            lift.update(tick)
        if self.robot.episode is not None:
            self.robot.execute(ControlAction.STOP, ControlRequest())
        return lift.name

    def _final_ball(self) -> tuple[list[float], list[str]]:
        xy = self.robot.scene.workcell.sim_state().ball_pos[:2]
        return [round(float(v), 4) for v in xy], self.task.targets_holding(xy)

    def close(self) -> None:
        self.robot.close()
