"""Every message type that crosses a process boundary, with units and shapes.

Import message classes from here; encode and decode them with :mod:`bivla.codec`.
"""

from bivla.messages.base import Message, message
from bivla.messages.common import ErrorReply, Heartbeat
from bivla.messages.fields import (
    MAX_BYTES,
    MAX_ITEMS,
    MAX_TEXT,
    ArraySpec,
    InvalidMessageError,
    fit_text,
)
from bivla.messages.language import (
    MAX_TEXTS,
    EmbedReply,
    EmbedRequest,
    Instruction,
)
from bivla.messages.policy import MAX_CHUNK_ROWS, ActionChunk, Observation
from bivla.messages.recorder import Empty, EpisodeList, RecorderStatus
from bivla.messages.robot import (
    MAX_EMBEDDING_DIM,
    MAX_PIXELS,
    MAX_STATE_ABS,
    ControlAction,
    ControlReply,
    ControlRequest,
    Event,
    EventKind,
    Frame,
    FrameEncoding,
    JointSample,
    Outcome,
    Phase,
    RobotMode,
    RobotStatus,
)

__all__ = [
    "MAX_BYTES",
    "MAX_CHUNK_ROWS",
    "MAX_EMBEDDING_DIM",
    "MAX_ITEMS",
    "MAX_PIXELS",
    "MAX_STATE_ABS",
    "MAX_TEXT",
    "MAX_TEXTS",
    "ActionChunk",
    "ArraySpec",
    "ControlAction",
    "ControlReply",
    "ControlRequest",
    "EmbedReply",
    "EmbedRequest",
    "Empty",
    "EpisodeList",
    "ErrorReply",
    "Event",
    "EventKind",
    "Frame",
    "FrameEncoding",
    "Heartbeat",
    "Instruction",
    "InvalidMessageError",
    "JointSample",
    "Message",
    "Observation",
    "Outcome",
    "Phase",
    "RecorderStatus",
    "RobotMode",
    "RobotStatus",
    "fit_text",
    "message",
]
