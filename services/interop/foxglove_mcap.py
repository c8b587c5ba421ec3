"""Convert a raw episode log (``bivla-msgpack`` MCAP) into an MCAP that Foxglove reads.

Every channel of the output is protobuf with a Foxglove schema (``mcap-protobuf-support``
embeds each schema's FileDescriptorSet, so any MCAP reader decodes it without bivla):

=================================  ========================  ===================================
topic                              schema                    from
=================================  ========================  ===================================
``bivla/{robot}/joints/leader``    ``foxglove.JointStates``  ``JointSample.leader``
``bivla/{robot}/joints/follower``  ``foxglove.JointStates``  ``JointSample.follower``
``bivla/{robot}/camera/{camera}``  ``foxglove.CompressedImage`` (jpeg) or ``foxglove.RawImage``
                                                             (rgb8), the frame's bytes unchanged
``bivla/{robot}/events``           ``foxglove.Log``          ``Event`` (kind, phase, outcome,
                                                             mode, reason, detail as text)
=================================  ========================  ===================================

A ``JointStates`` message names each joint (``joint1``..``joint4``, ``gripper``) with
``position`` (rad; m for the gripper), ``velocity`` (rad/s; m/s) and ``effort`` (observer torque,
N*m; N). Times: ``log_time``, ``publish_time`` and each message's ``timestamp`` are the
simulation time of the source message (ns). Metadata ``episode`` / ``episode_end`` are copied.
The raw log stays the record (it keeps ``seq``, ``mode`` and ``wall_time``, which Foxglove's
schemas have no field for); this is a view of it.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.JointState_pb2 import JointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import Message as Protobuf
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_protobuf.writer import Writer

from bivla.codec import decode
from bivla.errors import DecodeError
from bivla.joints import JOINT_NAMES
from bivla.messages import Event, Frame, FrameEncoding, JointSample, Message
from services.interop.events import Severity, event_text, severity
from services.recorder.recording.rawlog import read_log
from services.recorder.storage import atomic_write

ARM_TOPICS = ("leader", "follower")
"""``bivla/{robot}/joints`` becomes ``.../joints/leader`` and ``.../joints/follower``."""


@dataclass
class Converted:
    """What :func:`convert` wrote: messages per output topic and source messages skipped."""

    path: Path
    topics: Counter[str] = field(default_factory=Counter)
    skipped: int = 0
    complete: bool = True


def _stamp(seconds: float) -> Timestamp:
    stamp = Timestamp()
    stamp.FromNanoseconds(max(0, round(seconds * 1e9)))
    return stamp


def joint_states(sample: JointSample, arm: str) -> JointStates:
    """One arm of a joint sample; ``arm`` is ``leader`` or ``follower``."""
    state = getattr(sample, arm)
    joints = [
        JointState(name=name, position=state[0, i], velocity=state[1, i], effort=state[2, i])
        for i, name in enumerate(JOINT_NAMES)
    ]
    return JointStates(timestamp=_stamp(sample.time), joints=joints)


def image(frame: Frame) -> CompressedImage | RawImage:
    """The frame's bytes, unchanged, in Foxglove's image schema for its encoding."""
    if frame.encoding is FrameEncoding.JPEG:
        return CompressedImage(
            timestamp=_stamp(frame.time), frame_id=frame.camera, data=frame.data, format="jpeg"
        )
    return RawImage(
        timestamp=_stamp(frame.time),
        frame_id=frame.camera,
        width=frame.width,
        height=frame.height,
        encoding="rgb8",
        step=frame.width * 3,
        data=frame.data,
    )


_LEVEL = {Severity.INFO: Log.Level.INFO, Severity.WARNING: Log.Level.WARNING,
          Severity.ERROR: Log.Level.ERROR}  # fmt: skip


def log_entry(event: Event) -> Log:
    return Log(
        timestamp=_stamp(event.time),
        level=_LEVEL[severity(event)],
        message=event_text(event),
        name=f"bivla/{event.robot}",
    )


def foxglove_messages(topic: str, message: Message) -> list[tuple[str, Protobuf]]:
    """The ``(topic, protobuf)`` pairs one bivla message becomes (none for other types)."""
    if isinstance(message, JointSample):
        return [(f"{topic}/{arm}", joint_states(message, arm)) for arm in ARM_TOPICS]
    if isinstance(message, Frame):
        return [(topic, image(message))]
    if isinstance(message, Event):
        return [(topic, log_entry(message))]
    return []


def _metadata(path: Path) -> list[tuple[str, dict[str, str]]]:
    try:
        with open(path, "rb") as handle:
            return [(r.name, dict(r.metadata)) for r in make_reader(handle).iter_metadata()]
    except (McapError, OSError, ValueError, struct.error):
        return []  # a truncated log has no summary; its messages still convert


def _write(writer: Writer, result: Converted, pairs: Iterable[tuple[str, Protobuf]], t: int):
    """Write ``pairs`` at time ``t`` (ns), each topic's messages numbered from 0."""
    for topic, proto in pairs:
        sequence = result.topics[topic]
        writer.write_message(topic, proto, log_time=t, publish_time=t, sequence=sequence)
        result.topics[topic] += 1


def convert(
    source: Path, target: Path, compression: str = "zstd", chunk_kb: int = 256
) -> Converted:
    """Write ``target`` (Foxglove MCAP) from the raw log ``source``; returns the counts.

    Undecodable payloads and message types with no Foxglove form are skipped (counted). A
    truncated source converts up to its last complete chunk (``complete`` is False).

    Raises:
        StorageError: ``source`` cannot be read or ``target`` cannot be written.
    """
    logged, complete = read_log(source)
    result = Converted(target, complete=complete)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            writer = Writer(
                handle, chunk_size=chunk_kb * 1024, compression=CompressionType[compression.upper()]
            )
            for name, data in _metadata(source):
                writer.add_metadata(name, data)
            for item in logged:
                try:
                    pairs = foxglove_messages(item.topic, decode(item.payload))
                except DecodeError:
                    pairs = []
                if not pairs:
                    result.skipped += 1
                _write(writer, result, pairs, item.publish_time)
            writer.finish()

    atomic_write(target, write)
    return result
