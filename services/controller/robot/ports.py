"""What the robot talks to, as small interfaces: where its messages go (:class:`Outputs`), how
it asks for action chunks (:class:`PolicyLink`), its frame source (:class:`FrameSourceLike`), and
the instruction its episodes run under. :mod:`services.controller.robot.transport` implements
them over Zenoh, :mod:`services.controller.streaming.loop_side` for a realtime robot's streamer,
the evaluation in-process."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bivla.messages import ActionChunk, Event, Frame, JointSample, Observation
from services.controller.sim.frames import FrameSettings


@dataclass(frozen=True)
class Instruction:
    """The operator's instruction the next episodes run under (``set_instruction``).

    Attributes:
        text: the instruction.
        embedding: its ``(D,)`` float32 embedding, or ``None`` (for a policy without language;
            over Zenoh the control handler asks the language service for a missing one).
        encoder: the encoder that made ``embedding``.
    """

    text: str
    embedding: np.ndarray | None = None
    encoder: str | None = None


class Outputs(Protocol):
    """Where the robot's messages go (a Zenoh publisher thread, or a list in tests)."""

    def joints(self, sample: JointSample) -> None: ...
    def frame(self, frame: Frame) -> None: ...
    def event(self, event: Event) -> None: ...


class FrameSourceLike(Protocol):
    """What the robot needs of a frame source (:class:`~services.controller.sim.frames.FrameSource`
    or the streamer's :class:`~services.controller.streaming.loop_side.SharedFrameSource`)."""

    def capture(self, episode: str | None) -> None: ...
    def latest(self) -> dict[str, Frame]: ...
    def available(self) -> int: ...
    def forget(self) -> None: ...
    def close(self) -> None: ...


FrameFactory = Callable[[Any, str, FrameSettings], FrameSourceLike]
"""(workcell, task name, frame settings) -> the frame source of a new scene."""


class PolicyLink(Protocol):
    """How chunks are asked for. ``submit`` must not block (realtime); ``request`` blocks."""

    def submit(
        self, observation: Observation, done: Callable[[ActionChunk | None, str | None], None]
    ) -> None: ...
    def request(self, observation: Observation, timeout: float) -> ActionChunk: ...
