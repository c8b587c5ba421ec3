"""The robot's outputs during an evaluation trial: its events (phases, outcome), joint angles
downsampled for plots, and the frames of the trials chosen for video."""

from __future__ import annotations

from typing import Any, Final

from bivla.messages import Event, EventKind, Frame, JointSample, Outcome
from services.evaluation.trials.results import Trajectory

JOINT_EVERY: Final = 50
"""Keep one joint sample in this many (1 kHz -> 20 Hz) for the plots."""
VIDEO_EVERY: Final = 4
"""Keep one camera frame in this many (100 Hz -> 25 fps) for the videos."""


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
    """Phases (s after the start), outcome, duration, watchdog and fault reasons, and the first
    ball lifted (``None``: none) of ``episode`` from the robot's events (as
    :class:`bivla.robot_client.RobotClient` reads them)."""
    start, summary = 0.0, {"phases": {}, "outcome": None, "duration_s": 0.0, "watchdog": [],
                           "fault": "", "first_lifted": None}  # fmt: skip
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
            summary["first_lifted"] = str(event.detail.get("first_lifted", "")) or None
            if event.outcome is Outcome.FAULT and not summary["fault"]:
                summary["fault"] = event.reason  # e.g. a hold past hold_timeout_s
    return summary
