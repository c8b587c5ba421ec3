"""Messages of the operator instruction path and the language service."""

from __future__ import annotations

from typing import Annotated, Final

import numpy as np

from bivla.messages.base import Message, message
from bivla.messages.fields import ArraySpec, InvalidMessageError
from bivla.messages.robot import MAX_EMBEDDING_DIM

MAX_TEXTS: Final = 1024
"""Most texts one :class:`EmbedRequest` may ask for (and rows of an :class:`EmbedReply`)."""


@message
class Instruction(Message):
    """An operator's natural-language instruction, on ``bivla/operator/instruction``.

    Attributes:
        id: unique instruction id (set by the sender).
        text: the instruction, e.g. ``"put ball upward"``.
        robot: the robot it is meant for.
        wall_time: Unix time it was issued, s.
    """

    TYPE = "instruction"
    id: str
    text: str
    robot: str
    wall_time: float


@message
class EmbedRequest(Message):
    """Query payload of ``bivla/language/embed``: the texts to embed.

    Attributes:
        texts: the texts, 1 to :data:`MAX_TEXTS` of them.
    """

    TYPE = "embed_request"
    texts: list[str]

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.texts:
            raise InvalidMessageError("EmbedRequest.texts: at least one text is needed")
        if len(self.texts) > MAX_TEXTS:
            raise InvalidMessageError(
                f"EmbedRequest.texts: {len(self.texts)} texts, at most {MAX_TEXTS}"
            )


@message
class EmbedReply(Message):
    """Reply of ``bivla/language/embed``.

    Attributes:
        vectors: ``(N, D)`` float32, one L2-normalised row per requested text, in order;
            ``N <= MAX_TEXTS``, ``D <= MAX_EMBEDDING_DIM``.
        encoder: name of the encoder (``minilm``, ``siglip``, ``distilbert``, ...).
        dim: D.
        compute_ms: time spent computing the uncached rows, ms.
    """

    TYPE = "embed_reply"
    vectors: Annotated[
        np.ndarray, ArraySpec("float32", (None, None), (MAX_TEXTS, MAX_EMBEDDING_DIM))
    ]
    encoder: str
    dim: int
    compute_ms: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.vectors.shape[1] != self.dim:
            raise InvalidMessageError(
                f"EmbedReply: vectors have {self.vectors.shape[1]} columns, dim says {self.dim}"
            )
