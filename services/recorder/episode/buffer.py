"""One episode's streams in memory: what the recorder collected between start and end events.

No zenoh here: the buffer takes decoded messages, whoever delivers them (the live recorder or
the recovery of a raw MCAP log).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bivla.joints import STATE_DIM
from bivla.messages import Event, Frame, JointSample


@dataclass
class EpisodeInfo:
    """Facts about an episode, from its ``episode_started`` and ``episode_ended`` events.

    Attributes:
        episode_id: the robot's episode id.
        task, condition, seed, instruction, mode: from the start event's ``detail``.
        outcome: from the end event (``None`` while running or when no end event came).
        start_time, end_time: simulation time of the start and end events, s.
    """

    episode_id: str
    task: str = ""
    condition: str = ""
    seed: int = -1
    instruction: str = ""
    mode: str = ""
    outcome: str | None = None
    start_time: float | None = None
    end_time: float | None = None

    def apply(self, event: Event) -> None:
        """Take the facts an ``episode_started`` / ``episode_ended`` event carries."""
        if event.kind == "episode_started":
            detail = event.detail
            self.task = str(detail.get("task", ""))
            self.condition = str(detail.get("condition", ""))
            self.seed = int(detail.get("seed", -1))
            self.instruction = str(detail.get("instruction", ""))
            self.mode = str(detail.get("mode", ""))
            self.start_time = event.time
        elif event.kind == "episode_ended":
            self.outcome = None if event.outcome is None else str(event.outcome)
            self.end_time = event.time


@dataclass
class JointRecord:
    """The 1 kHz joint record of an episode.

    Attributes:
        time: ``(N,)`` float64 simulation time, s.
        seq: ``(N,)`` int64 tick counter.
        leader, follower: ``(N, 15)`` float64 joint states flattened in ``STATE_NAMES`` order.
    """

    time: np.ndarray
    seq: np.ndarray
    leader: np.ndarray
    follower: np.ndarray

    def __len__(self) -> int:
        return len(self.time)


@dataclass
class EpisodeBuffer:
    """Messages of one episode as they arrive (any order; sorted when finished)."""

    info: EpisodeInfo
    joints: list[JointSample] = field(default_factory=list)
    frames: dict[str, list[Frame]] = field(default_factory=dict)
    last_activity: float = 0.0

    def add(self, message: JointSample | Frame | Event, now: float) -> None:
        self.last_activity = now
        if isinstance(message, JointSample):
            self.joints.append(message)
        elif isinstance(message, Frame):
            self.frames.setdefault(message.camera, []).append(message)
        elif isinstance(message, Event):
            self.info.apply(message)

    @property
    def ended(self) -> bool:
        return self.info.end_time is not None

    def joint_record(self) -> JointRecord:
        """The joints sorted by seq, duplicates removed."""
        by_seq = {sample.seq: sample for sample in self.joints}
        samples = [by_seq[s] for s in sorted(by_seq)]
        n = len(samples)
        leader = np.empty((n, STATE_DIM))
        follower = np.empty((n, STATE_DIM))
        for i, sample in enumerate(samples):
            leader[i] = sample.leader.reshape(-1)
            follower[i] = sample.follower.reshape(-1)
        return JointRecord(
            time=np.array([s.time for s in samples], dtype=np.float64),
            seq=np.array([s.seq for s in samples], dtype=np.int64),
            leader=leader,
            follower=follower,
        )

    def sorted_frames(self) -> dict[str, list[Frame]]:
        """Each camera's frames sorted by seq, duplicates removed."""
        result = {}
        for camera, frames in self.frames.items():
            by_seq = {frame.seq: frame for frame in frames}
            result[camera] = [by_seq[s] for s in sorted(by_seq)]
        return result
