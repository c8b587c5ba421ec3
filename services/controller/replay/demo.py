"""Scripted demonstrations recorded in-process: the robot's teleop episode, as a leader record.

Used by the replay policy (``scripted:TASK:CONDITION:SEED``) and by tests; it runs the same
:class:`~services.controller.robot.robot.Robot` the service runs, in lockstep, without any network.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from bivla.messages import ControlAction, ControlRequest, Event, EventKind, Frame, JointSample
from services.controller.replay.policy import Demonstration, DemonstrationError
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings


@dataclass
class Collector:
    """An :class:`~services.controller.robot.robot.Outputs` that keeps what an episode produced."""

    keep_frames: bool = False
    samples: list[JointSample] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)

    def joints(self, sample: JointSample) -> None:
        if sample.episode is not None:
            self.samples.append(sample)

    def frame(self, frame: Frame) -> None:
        if self.keep_frames and frame.episode is not None:
            self.frames.append(frame)

    def event(self, event: Event) -> None:
        self.events.append(event)

    def outcome(self) -> Event | None:
        return next((e for e in self.events if e.kind is EventKind.EPISODE_ENDED), None)


def run_scripted_episode(
    task: str, condition: str, seed: int, collector: Collector | None = None
) -> Collector:
    """Run one scripted-operator teleop episode in lockstep and collect its outputs."""
    collector = collector or Collector()
    settings = RobotSettings(clock="lockstep", task=task, condition=condition, seed=seed)
    robot = Robot(settings, collector)
    try:
        robot.submit(ControlAction.START, ControlRequest(mode="teleop"))
        stop = threading.Event()
        while collector.outcome() is None:
            robot.run(stop, max_ticks=1000)
    finally:
        robot.close()
    return collector


def scripted_demonstration(task: str, condition: str, seed: int) -> Demonstration:
    """The leader record of a successful scripted teleop episode.

    Raises:
        DemonstrationError: the scripted episode did not succeed.
    """
    collector = run_scripted_episode(task, condition, seed)
    ended = collector.outcome()
    if ended is None or ended.outcome is None or ended.outcome.value != "success":
        outcome = ended.outcome if ended else "none"
        raise DemonstrationError(f"scripted {task}/{condition} seed {seed} ended {outcome}")
    start = collector.samples[0].time - 0.001
    times = np.array([s.time - start for s in collector.samples])
    leader = np.stack([s.leader.reshape(-1) for s in collector.samples])
    return Demonstration(times, leader, f"scripted-{task}-{condition}-s{seed}")
