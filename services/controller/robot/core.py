"""The robot's state and its loop: one simulated leader/follower workcell under 1 kHz control.

:class:`RobotCore` owns the simulator and the controller and is driven from one thread (the
loop): ``run(stop)`` paces ticks, executes queued control commands between ticks (through
:meth:`RobotCore.execute`, which :class:`~services.controller.robot.robot.Robot` implements),
publishes every
joint sample, camera frames every camera period and events through an :class:`Outputs`, and in
``autonomous`` episodes feeds the chunk executor from a :class:`PolicyLink`. Nothing here
imports zenoh: :mod:`services.controller.robot.transport` supplies the outputs and links.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Final

from bivla.errors import BivlaError
from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlRequest,
    Event,
    EventKind,
    JointSample,
    Observation,
    Outcome,
    RobotStatus,
)
from services.controller.control.controller import FOLLOWER, LEADER
from services.controller.control.modes import Mode
from services.controller.robot.episode import (
    AutonomousEpisode,
    Episode,
    Progress,
)
from services.controller.robot.executor import ChunkExecutor
from services.controller.robot.ports import (
    FrameFactory,
    FrameSourceLike,
    Instruction,
    Outputs,
    PolicyLink,
)
from services.controller.robot.settings import RobotSettings
from services.controller.runtime.command_queue import CommandQueue
from services.controller.runtime.loopthread import LoopThread, frozen_heap
from services.controller.runtime.looptimer import ClockMode, LoopTimer
from services.controller.runtime.oscounters import ThreadCounters
from services.controller.sim.frames import FrameSource
from services.controller.sim.scene import PlantFactory, Scene, load_scene

log = logging.getLogger(__name__)

SETTLE_TICKS: Final = 100
"""Ticks (0.1 s, the follower holding) a lockstep robot runs right after a reset, rounded up so
the next episode starts on a camera frame. A lockstep scene then waits, frozen, for its start:
the ticks between a reset and a start do not depend on how fast the commands arrive, so an
episode's outcome depends only on (policy, task, condition, seed) -- over Zenoh (`bivla run`)
as in-process (`bivla eval`)."""
IDLE_FRAME_LOOPS: Final = 100
"""A waiting lockstep scene re-sends its last frames every this many loop passes (0.1 s of wall
time), so a viewer that joins between episodes sees the scene."""


class RobotCore(ABC):
    """The robot's state, loop, outputs, events and status; :class:`Robot` adds the control
    commands. See the module docstring; all methods but :meth:`submit` and
    :meth:`status_snapshot` belong to the loop thread."""

    def __init__(
        self,
        settings: RobotSettings,
        outputs: Outputs,
        policy: PolicyLink | None = None,
        frames: FrameFactory | None = None,
        frames_wanted: Callable[[], bool] | None = None,
        joints_every: int = 1,
        plant_factory: PlantFactory | None = None,
    ) -> None:
        """``frames`` builds each scene's frame source (default: render in this process, on
        the loop thread in lockstep and on a render thread in realtime). ``frames_wanted``
        (lockstep, default frame source): whether anyone takes the frames now; while it says
        no, a frame is drawn only for an observation (the same pixels, a tenth of the cost).
        ``joints_every``: give ``outputs`` the joint sample of one tick in this many (an
        evaluation keeps 20 Hz; the service publishes every tick). ``plant_factory``: the arms
        each scene drives (default the simulated ones; ``services.arms`` has real ones)."""
        self.plant_factory = plant_factory
        self.settings = settings
        self._joints_every = max(1, int(joints_every))
        self._frames_factory = frames
        self._frames_wanted = frames_wanted
        self.outputs = outputs
        self.policy = policy
        self.commands = CommandQueue()
        self.timer = LoopTimer(
            ClockMode.REALTIME, capacity=120_000, spin_margin=settings.spin_margin()
        )
        self.executor = ChunkExecutor(settings.executor())
        self.seq = 0
        self.episode: Episode | None = None
        self.episodes_run = 0
        self.watchdog_holds = 0
        self.loop_counters: ThreadCounters | None = None
        """What the OS did to the loop thread during the last :meth:`run` (after it ends)."""
        self.policy_model: str | None = None
        self.last_outcome: Outcome | None = None
        self.instruction: Instruction | None = None
        # (episode asked for, chunk or None, error, round trip ms) from the policy link's thread
        self._chunks: collections.deque[
            tuple[AutonomousEpisode, ActionChunk | None, str | None, float]
        ] = collections.deque()
        self._last_mode: Mode | None = None
        self._status: RobotStatus | None = None
        self._frame_every = max(1, round(settings.camera_period_s / 0.001))
        self.scene: Scene = load_scene(
            settings.task, settings.condition, settings.seed, self.timer,
            plant_factory=plant_factory,
        )  # fmt: skip
        self.frames = self._frame_source()
        self.settle()
        self._publish_status()

    # -- public, any thread -----------------------------------------------------------------
    def submit(self, action: ControlAction, request: ControlRequest):
        """Queue a control command for the loop thread; returns a future of RobotStatus."""
        return self.commands.submit(action, request)

    def refuse_commands(self) -> None:
        """Once the loop has stopped for good: queued and later commands are refused at once
        (``unavailable``), so no control request waits for a loop that will not run."""
        self.commands.close("the robot is shutting down")

    def status_snapshot(self) -> RobotStatus:
        """The status as of the last tick (safe from any thread)."""
        return self._status  # type: ignore[return-value]

    @abstractmethod
    def execute(self, action: ControlAction, request: ControlRequest) -> RobotStatus:
        """Carry out one control command on the loop thread (between two ticks)."""

    # -- the loop ---------------------------------------------------------------------------
    def run(
        self,
        stop: threading.Event,
        max_ticks: int | None = None,
        progress: Callable[[], None] | None = None,
    ) -> None:
        """Tick until ``stop`` is set (or ``max_ticks`` loop passes ran); ``progress`` is called
        every 100 passes (the service's heartbeat). A lockstep robot does not tick between
        episodes: its scene waits, settled by the reset, for the start."""
        timer, ticks, s = self.timer, 0, self.settings
        thread = LoopThread(s.loop_nice, s.loop_cpu)
        with frozen_heap(s.clock == "realtime"):
            timer.start()
            try:
                while not stop.is_set() and (max_ticks is None or ticks < max_ticks):
                    self._loop_pass(ticks)
                    ticks += 1
                    if progress is not None and ticks % 100 == 0:
                        progress()
                    if ticks % 1000 == 0:
                        thread.refresh()
            finally:
                self.loop_counters = thread.counters()

    def _loop_pass(self, ticks: int) -> None:
        """Wait for the tick's deadline, run queued commands, then tick (or, a lockstep scene
        waiting for its start, only look after it)."""
        s, timer = self.settings, self.timer
        lockstep = s.clock == "lockstep" and self.episode is not None
        timer.mode = ClockMode.LOCKSTEP if lockstep else ClockMode.REALTIME
        timer.wait()
        self.commands.drain(self.execute)
        if s.clock == "lockstep" and self.episode is None:
            self._wait_for_start(resend_frames=ticks % IDLE_FRAME_LOOPS == 0)
        else:
            self.tick()
        timer.done()

    def tick(self) -> None:
        """One 1 kHz period: leader side, controller + physics, outputs, judge."""
        progress = Progress()
        episode = self.episode
        if isinstance(episode, AutonomousEpisode):
            self._feed_executor(episode)
        if episode is not None:
            episode.before_tick(progress)
        self.scene.loop.tick()
        self.seq += 1
        if episode is not None:
            episode.after_tick(progress)
        self._publish_tick()
        self._report(progress)

    def _publish_tick(self) -> None:
        episode = self.episode
        episode_id = episode.info.id if episode is not None else None
        if self.seq % self._joints_every == 0:
            self._publish_joints(episode_id)
        if self.seq % self._frame_every == 0:
            self.frames.capture(episode_id)
        self._note_mode()

    def _publish_joints(self, episode_id: str | None) -> None:
        controller = self.scene.controller
        self.outputs.joints(
            JointSample(
                time=self.scene.workcell.time,
                seq=self.seq,
                mode=controller.mode,
                leader=controller.joint_state(LEADER),
                follower=controller.joint_state(FOLLOWER),
                episode=episode_id,
                wall_time=time.time(),
            )
        )

    def _note_mode(self) -> None:
        """A ``mode_changed`` event (and a new status) when the controller's mode changed."""
        controller = self.scene.controller
        if controller.mode is not self._last_mode:
            self._last_mode = controller.mode
            self._event(
                EventKind.MODE_CHANGED,
                mode=controller.mode,
                reason=controller.fault_reason or "",
            )
            self._publish_status()

    def _wait_for_start(self, resend_frames: bool) -> None:
        """A loop pass of a waiting lockstep scene: no tick, only mode changes and (when told)
        the last frames again, outside any episode."""
        self._note_mode()
        if resend_frames:
            for frame in self.frames.latest().values():
                self.outputs.frame(dataclasses.replace(frame, episode=None))

    def settle(self) -> None:
        """Lockstep only: tick :data:`SETTLE_TICKS` idle (or a few more, so the next episode
        starts on a camera frame: its first observation shows the new scene)."""
        if self.settings.clock != "lockstep":
            return
        for _ in range(SETTLE_TICKS + (-(self.seq + SETTLE_TICKS)) % self._frame_every):
            self.tick()

    def _report(self, progress: Progress) -> None:
        for phase, _ in progress.phases:
            self._event(EventKind.PHASE, phase=phase)
        if progress.watchdog:
            self.watchdog_holds += progress.new_hold
            self._event(EventKind.WATCHDOG, reason=progress.watchdog)
        controller = self.scene.controller
        if controller.mode is Mode.FAULT and self.episode is not None:
            self._event(EventKind.FAULT, reason=controller.fault_reason or "fault")
            self._end_episode(Outcome.FAULT, controller.fault_reason or "fault")
        elif progress.outcome is not None:
            self._end_episode(progress.outcome, progress.reason)
        if progress.phases:
            self._publish_status()

    # -- autonomous -------------------------------------------------------------------------
    def _feed_executor(self, episode: AutonomousEpisode) -> None:
        while self._chunks:
            asked_by, *reply = self._chunks.popleft()
            if asked_by is episode:  # a late reply to an earlier episode is dropped
                self._receive(episode, *reply)
        if self.frames.available() < 2:
            # A new scene's render thread has not drawn yet (realtime): ask on a later tick.
            self.frames.capture(episode.info.id)
            if self.frames.available() < 2:
                return
        observation = episode.want_request()
        if observation is None:
            return
        if self.policy is None:
            self._receive(episode, None, "no policy link")
        elif self.settings.clock == "lockstep":
            self._request_blocking(episode, observation)
        else:
            sent = time.perf_counter()
            self.policy.submit(
                observation,
                lambda c, e: self._chunks.append(
                    (episode, c, e, (time.perf_counter() - sent) * 1e3)
                ),
            )

    def _request_blocking(self, episode: AutonomousEpisode, observation: Observation) -> None:
        sent = time.perf_counter()
        try:
            chunk = self.policy.request(observation, self.settings.policy_timeout_s)
        except BivlaError as exc:
            self._receive(episode, None, str(exc))
            return
        self._receive(episode, chunk, None, (time.perf_counter() - sent) * 1e3)

    def _receive(
        self,
        episode: AutonomousEpisode,
        chunk: ActionChunk | None,
        error: str | None,
        round_trip_ms: float | None = None,
    ) -> None:
        if chunk is None:
            log.warning("policy request failed: %s", error)
        else:
            self.policy_model = chunk.model_id
        episode.receive(chunk, round_trip_ms, error)

    def build_observation(self, now: float, seq: int) -> Observation:
        """The policy's view now: follower state, latest frames, instruction embedding."""
        frames = self.frames.latest()
        instruction = self.instruction or Instruction("")
        return Observation(
            robot=self.settings.robot,
            episode=self.episode.info.id if self.episode else "",
            seq=seq,
            time=now,
            follower=self.scene.controller.joint_state(FOLLOWER),
            overhead=frames["overhead"],
            gripper=frames["gripper"],
            instruction=instruction.text,
            embedding=instruction.embedding,
            encoder=instruction.encoder,
        )

    # -- helpers (the command handlers of Robot use them too) -----------------------------
    def _end_episode(self, outcome: Outcome, reason: str) -> None:
        episode = self.episode
        if episode is None:
            return
        episode.close()
        self.episode = None
        self.last_outcome = outcome
        if self.scene.controller.mode in (Mode.TELEOP, Mode.AUTONOMOUS):
            self.scene.controller.set_mode(Mode.HOLD)
        self._event(
            EventKind.EPISODE_ENDED,
            episode=episode.info.id,
            outcome=outcome,
            reason=reason,
            detail={
                **episode.info.detail(),
                "duration": round(episode.now(), 3),
                **episode.stats(),
            },
        )
        self._publish_status()

    def _event(self, kind: EventKind, episode: str | None = None, **fields) -> None:
        if episode is None and self.episode is not None:
            episode = self.episode.info.id
        self.outputs.event(
            Event(
                time=self.scene.workcell.time,
                wall_time=time.time(),
                robot=self.settings.robot,
                kind=kind,
                episode=episode,
                **fields,
            )
        )

    def _publish_status(self) -> RobotStatus:
        scene, episode = self.scene, self.episode
        controller = scene.controller
        instruction = self.instruction
        self._status = RobotStatus(
            robot=self.settings.robot,
            mode=controller.mode,
            clock=self.settings.clock,
            sim_time=scene.workcell.time,
            task=scene.info.task,
            condition=scene.info.condition,
            seed=scene.info.seed,
            episode=episode.info.id if episode else None,
            phase=episode.phase if episode else None,
            instruction=instruction.text if instruction else scene.info.instruction,
            encoder=instruction.encoder if instruction else None,
            last_outcome=self.last_outcome,
            policy_model=self.policy_model,
            fault_reason=controller.fault_reason,
        )
        return self._status

    def _frame_source(self) -> FrameSourceLike:
        scene, settings = self.scene, self.settings.frame_settings()
        if self._frames_factory is not None:
            return self._frames_factory(scene.workcell, scene.info.task, settings)
        wanted = self._frames_wanted
        return FrameSource(
            scene.workcell,
            settings,
            self.outputs.frame,
            asynchronous=self.settings.clock == "realtime",
            eager=None if wanted is None else lambda _seq: wanted(),
        )

    def close(self) -> None:
        if self.episode is not None:
            self._end_episode(Outcome.STOPPED, "robot shutting down")
        self.frames.close()
