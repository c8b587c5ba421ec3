"""Messages of the recorder's queryables ``bivla/recorder/{status,episodes}``."""

from __future__ import annotations

from bivla.messages.base import Message, message


@message
class RecorderStatus(Message):
    """Reply of ``bivla/recorder/status``.

    Attributes:
        recording: an episode is being recorded now. episode: its id.
        episodes_written: complete episodes written since start.
        root: folder the recorder writes to.
        dropped: messages dropped because the writer fell behind.
        malformed: undecodable messages skipped.
    """

    TYPE = "recorder_status"
    recording: bool
    root: str
    episodes_written: int
    episode: str | None = None
    dropped: int = 0
    malformed: int = 0


@message
class EpisodeList(Message):
    """Reply of ``bivla/recorder/episodes``: ids of the complete episodes on disk.

    Attributes:
        episodes: the episode ids, in dataset order.
    """

    TYPE = "episode_list"
    episodes: list[str]


@message
class Empty(Message):
    """Payload of queries that need no arguments (status, list)."""

    TYPE = "empty"
