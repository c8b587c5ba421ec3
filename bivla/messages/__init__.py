"""Every message type that crosses a process boundary, with units and shapes.

Import message classes from here; encode and decode them with :mod:`bivla.codec`.
"""

from bivla.messages.base import Message, message
from bivla.messages.common import ErrorReply, Heartbeat
from bivla.messages.fields import ArraySpec, InvalidMessageError
from bivla.messages.language import EmbedReply, EmbedRequest, Instruction, InstructionEmbedding
from bivla.messages.policy import ActionChunk, Observation
from bivla.messages.recorder import Empty, EpisodeList, RecorderStatus
from bivla.messages.robot import (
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
    "InstructionEmbedding",
    "InvalidMessageError",
    "JointSample",
    "Message",
    "Observation",
    "Outcome",
    "Phase",
    "RecorderStatus",
    "RobotMode",
    "RobotStatus",
    "message",
]
