"""The raw log of an episode: every message as received, in an MCAP file.

Topic = the key expression, ``log_time`` = receive time, ``publish_time`` = the message's source
(simulation) time, both in ns; payload = the bivla msgpack bytes (message encoding
``bivla-msgpack``, the message type in the channel metadata). A log is written as
``<id>.mcap.part`` and renamed to ``<id>.mcap`` once the episode ended, or to
``<id>.incomplete.mcap`` when the recorder stops mid-episode; a ``.part`` left by a crash is
still readable up to its last complete chunk. :meth:`EpisodeLog.sync` ends the open chunk and
fsyncs, so what was written before it survives a crash (the recorder syncs on the episode's end
event: a finished episode is never lost).
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import StreamReader, make_reader
from mcap.records import Channel, Message
from mcap.writer import CompressionType, Writer

from services.recorder.storage import fsync_dir, storage_errors

MESSAGE_ENCODING = "bivla-msgpack"
PART = ".mcap.part"
DONE = ".mcap"
INCOMPLETE = ".incomplete.mcap"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]")


def log_name(episode_id: str) -> str:
    """File stem of an episode's log (characters outside ``[A-Za-z0-9_.-]`` become ``_``)."""
    return _UNSAFE.sub("_", episode_id) or "_"


@dataclass(frozen=True)
class LoggedMessage:
    """One logged message: ``topic`` (key), ``message_type``, ``payload`` and times (ns)."""

    topic: str
    message_type: str
    payload: bytes
    log_time: int
    publish_time: int


class EpisodeLog:
    """An MCAP file being written for one episode (not thread-safe: one writer thread).

    Raises:
        StorageError: the file cannot be created or written (disk full, permission).
    """

    def __init__(
        self, folder: Path, episode_id: str, compression: str = "zstd", chunk_kb: int = 256
    ) -> None:
        self.episode_id = episode_id
        self.stem = folder / log_name(episode_id)
        self.path = self.stem.with_name(self.stem.name + PART)
        self.count = 0
        with storage_errors(self.path):
            folder.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
            self._writer = Writer(
                self._file,
                chunk_size=chunk_kb * 1024,
                compression=CompressionType[compression.upper()],
            )
            self._writer.start(profile="", library="bivla-recorder")
            self._writer.add_metadata("episode", {"episode_id": episode_id})
        self._channels: dict[str, int] = {}

    def write(
        self, topic: str, message_type: str, payload: bytes, log_time: int, publish_time: int
    ) -> None:
        """Append one message (times in ns)."""
        with storage_errors(self.path):
            channel = self._channels.get(topic)
            if channel is None:
                channel = self._writer.register_channel(
                    topic, MESSAGE_ENCODING, 0, {"message_type": message_type}
                )
                self._channels[topic] = channel
            self._writer.add_message(channel, log_time, payload, publish_time, self.count)
            self.count += 1

    def sync(self) -> None:
        """Write the open chunk out and fsync the file: every message written so far is then
        readable from the ``.part`` after a crash (costs one small chunk and an fsync, ~ms)."""
        with storage_errors(self.path):
            self._writer.flush()
            os.fsync(self._file.fileno())

    def close(self, complete: bool, outcome: str | None = None) -> Path:
        """Finish the file (summary, footer), fsync and rename it; returns the final path.
        ``outcome`` is stored as metadata ``episode_end`` (read back by :func:`log_outcome`)."""
        final = self.stem.with_name(self.stem.name + (DONE if complete else INCOMPLETE))
        with storage_errors(self.path):
            self._writer.add_metadata("episode_end", {"outcome": outcome or ""})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self.path, final)
            fsync_dir(final.parent)
        return final

    def abandon(self) -> None:
        """Close the file without finishing it (after a write error)."""
        self._file.close()


def read_log(path: Path) -> tuple[list[LoggedMessage], bool]:
    """All messages of a log in file order and whether the file was complete (a truncated file
    yields what its complete chunks hold).

    Raises:
        StorageError: the file cannot be opened.
    """
    messages: list[LoggedMessage] = []
    channels: dict[int, Channel] = {}
    with storage_errors(path), open(path, "rb") as handle:
        try:
            for record in StreamReader(handle, emit_chunks=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    channel = channels[record.channel_id]
                    messages.append(
                        LoggedMessage(
                            channel.topic,
                            channel.metadata.get("message_type", ""),
                            record.data,
                            record.log_time,
                            record.publish_time,
                        )
                    )
        except (McapError, EOFError, ValueError, KeyError, struct.error):
            return messages, False
    return messages, True


def log_outcome(path: Path) -> str | None:
    """The outcome stored when a complete log was closed (a cheap seek through its summary);
    ``None`` when the log has no such metadata or cannot be read."""
    try:
        with open(path, "rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == "episode_end":
                    return record.metadata.get("outcome") or None
    except (McapError, OSError, ValueError, struct.error):
        return None
    return None


def iter_logs(folder: Path, suffix: str) -> Iterator[Path]:
    """Log files in ``folder`` whose names end with ``suffix``, sorted."""
    if folder.exists():
        yield from sorted(p for p in folder.iterdir() if p.name.endswith(suffix))
