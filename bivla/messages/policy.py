"""Messages of the policy query ``bivla/policy/chunk``."""

from __future__ import annotations

from typing import Annotated, Final

import numpy as np

from bivla.joints import N_JOINTS, STATE_DIM
from bivla.messages.base import Message, message
from bivla.messages.fields import ArraySpec, InvalidMessageError
from bivla.messages.robot import MAX_STATE_ABS, EmbeddingArray, Frame

MAX_CHUNK_ROWS: Final = 100_000
"""Most rows an :class:`ActionChunk` may carry (the robot accepts fewer: its
``max_chunk_rows``)."""

PolicyStateArray = Annotated[np.ndarray, ArraySpec("float64", (3, N_JOINTS), max_abs=MAX_STATE_ABS)]
"""A :data:`~bivla.messages.robot.JointStateArray` whose values are at most
:data:`MAX_STATE_ABS` in magnitude (1e300 is refused at decode: ``bad_request``)."""


@message
class Observation(Message):
    """What the policy sees; the query payload of ``bivla/policy/chunk``.

    It carries the instruction embedding, so any policy replica can answer it.

    Attributes:
        robot: robot id. episode: episode id.
        seq: request counter of this episode (echoed in the reply).
        time: time since the episode started, s.
        follower: follower joint state, ``(3, 5)`` (angle, velocity, torque), each value at
            most ``MAX_STATE_ABS`` in magnitude.
        overhead, gripper: the latest frames of both cameras.
        instruction: the instruction text ('' for policies without language).
        embedding: ``(D,)`` float32 embedding of the instruction, or ``None``.
        encoder: the encoder that made ``embedding``.
    """

    TYPE = "observation"
    robot: str
    episode: str
    seq: int
    time: float
    follower: PolicyStateArray
    overhead: Frame
    gripper: Frame
    instruction: str = ""
    embedding: EmbeddingArray | None = None
    encoder: str | None = None


@message
class ActionChunk(Message):
    """Reply of ``bivla/policy/chunk``: future leader values.

    Attributes:
        seq: the observation's ``seq``.
        time: the observation's ``time`` (row 0 is the target at ``time + dt``), s.
        dt: time between rows, s (0.01 for a 100 Hz policy).
        actions: ``(k, 15)`` float64 leader angle, velocity, torque in
            :data:`bivla.joints.STATE_NAMES` order, physical units; ``1 <= k <=
            MAX_CHUNK_ROWS``, each value at most ``MAX_STATE_ABS`` in magnitude.
        model_id: identifies the checkpoint. encoder: its text encoder, or ``None``.
        inference_ms: model time for this chunk, ms.
    """

    TYPE = "action_chunk"
    seq: int
    time: float
    dt: float
    actions: Annotated[
        np.ndarray,
        ArraySpec("float64", (None, STATE_DIM), (MAX_CHUNK_ROWS,), max_abs=MAX_STATE_ABS),
    ]
    model_id: str
    encoder: str | None = None
    inference_ms: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dt <= 0 or len(self.actions) == 0:
            raise InvalidMessageError(
                f"ActionChunk: needs dt > 0 and at least one row, got dt={self.dt}, "
                f"{len(self.actions)} rows"
            )
