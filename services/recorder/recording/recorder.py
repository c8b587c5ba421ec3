"""The recorder's logic: route messages to per-episode raw logs and buffers, finish episodes,
hand them to the background writer. No zenoh: ``main`` feeds :meth:`Recorder.on_message`."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bivla.codec import encode
from bivla.messages import Event, EventKind, Frame, JointSample, Message, RecorderStatus
from services.recorder.dataset.writer import DatasetWriter
from services.recorder.episode.buffer import EpisodeBuffer, EpisodeInfo
from services.recorder.errors import StorageError
from services.recorder.recording import rawlog
from services.recorder.recording.background import BackgroundWriter
from services.recorder.recording.recovery import recover
from services.recorder.recording.settings import RecorderSettings

log = logging.getLogger(__name__)


@dataclass
class OpenEpisode:
    buffer: EpisodeBuffer
    log: rawlog.EpisodeLog
    opened: float = field(default_factory=time.monotonic)


def _ns(seconds: float) -> int:
    return max(0, round(seconds * 1e9))


class Recorder:
    """Records every episode of one robot (thread-safe).

    Layout under ``settings.root``: ``raw/<episode>.mcap`` (raw logs) and ``dataset/``
    (LeRobotDataset v3.0). Opening runs :func:`~services.recorder.recording.recovery.recover`.

    Raises (constructor):
        StorageError: the root is not writable.
    """

    def __init__(self, settings: RecorderSettings, clock: Callable[[], float] = time.monotonic):
        self.settings = settings
        self.raw = settings.raw_path
        self._clock = clock
        self._lock = threading.Lock()
        self._open: dict[str, OpenEpisode] = {}
        self._closed: set[str] = set()
        self.outside = 0
        self.late = 0
        self.errors = 0
        writer = DatasetWriter(settings.dataset_path, settings.video_codec, settings.video_crf)
        self.background = BackgroundWriter(writer, settings.only_success)
        found = recover(
            self.raw, self.episode_ids(), settings.mcap_compression, settings.only_success
        )
        for buffer in found.to_write:
            self._closed.add(buffer.info.episode_id)
            self.background.submit(buffer)

    @property
    def dataset_root(self) -> Path:
        return self.background.writer.root

    def episode_ids(self) -> list[str]:
        """Ids of the episodes in the dataset."""
        return [str(e.get("episode_id", "")) for e in self.background.writer.episodes]

    def on_message(
        self, key: str, message: Message, received_at: float, payload: bytes = b""
    ) -> None:
        """Take one received message (``received_at``: Unix time, s; ``payload``: its bytes as
        received, logged verbatim; re-encoded when empty)."""
        if not isinstance(message, JointSample | Frame | Event):
            return
        episode_id = message.episode
        with self._lock:
            if episode_id is None:
                self._log_outside(key, message, received_at, payload)
                return
            if episode_id in self._closed:
                self.late += 1
                return
            entry = self._open.get(episode_id) or self._start(episode_id)
            if entry is None:
                return
            try:
                entry.log.write(
                    key,
                    message.TYPE,
                    payload or encode(message),
                    _ns(received_at),
                    _ns(message.time),
                )
            except StorageError as exc:
                self._fail(episode_id, entry, exc)
                return
            entry.buffer.add(message, self._clock())
            if isinstance(message, Event) and message.kind == EventKind.EPISODE_ENDED:
                self._make_durable(episode_id, entry)

    def _make_durable(self, episode_id: str, entry: OpenEpisode) -> None:
        """Sync the log on the episode's end event: from here a crash cannot lose the episode
        (start-up recovery rebuilds it from the ``.part``); the grace period only waits for
        stragglers."""
        try:
            entry.log.sync()
        except StorageError as exc:
            self._fail(episode_id, entry, exc)
            return
        log.info("episode %s ended (%s): its raw log is on disk", episode_id,
                 entry.buffer.info.outcome)  # fmt: skip

    def _log_outside(
        self, key: str, message: Message, received_at: float, payload: bytes = b""
    ) -> None:
        """Events between episodes (reset, mode changes) go to every open log."""
        if not isinstance(message, Event) or not self._open:
            self.outside += 1
            return
        for episode_id, entry in list(self._open.items()):
            try:
                entry.log.write(
                    key,
                    message.TYPE,
                    payload or encode(message),
                    _ns(received_at),
                    _ns(message.time),
                )
            except StorageError as exc:
                self._fail(episode_id, entry, exc)

    def _start(self, episode_id: str) -> OpenEpisode | None:
        try:
            episode_log = rawlog.EpisodeLog(
                self.raw, episode_id, self.settings.mcap_compression, self.settings.mcap_chunk_kb
            )
        except StorageError as exc:
            self.errors += 1
            self._closed.add(episode_id)
            log.error("cannot record episode %s: %s", episode_id, exc)
            return None
        entry = OpenEpisode(EpisodeBuffer(EpisodeInfo(episode_id)), episode_log, self._clock())
        self._open[episode_id] = entry
        log.info("recording episode %s", episode_id)
        return entry

    def _fail(self, episode_id: str, entry: OpenEpisode, exc: StorageError) -> None:
        self.errors += 1
        log.error("episode %s abandoned: %s", episode_id, exc)
        entry.log.abandon()
        del self._open[episode_id]
        self._closed.add(episode_id)

    def poll(self) -> None:
        """Finish episodes whose end event is ``grace_s`` old; abandon silent ones. Call it
        often (the main loop does, every ~50 ms)."""
        now = self._clock()
        with self._lock:
            for episode_id, entry in list(self._open.items()):
                idle = now - entry.buffer.last_activity
                if entry.buffer.ended and idle >= self.settings.grace_s:
                    self._finish(episode_id, entry, complete=True)
                elif idle > self.settings.idle_timeout_s or (
                    now - entry.opened > self.settings.max_episode_s
                ):
                    log.warning(
                        "episode %s abandoned: no end event (idle %.1f s)", episode_id, idle
                    )
                    self._finish(episode_id, entry, complete=False)

    def _finish(self, episode_id: str, entry: OpenEpisode, complete: bool) -> None:
        del self._open[episode_id]
        self._closed.add(episode_id)
        try:
            path = entry.log.close(complete, entry.buffer.info.outcome)
        except StorageError as exc:
            self.errors += 1
            log.error("episode %s: raw log not finished: %s", episode_id, exc)
            return
        log.info("episode %s raw log: %s (%d messages)", episode_id, path, entry.log.count)
        if complete:
            self.background.submit(entry.buffer)

    def status(self, dropped: int = 0, malformed: int = 0) -> RecorderStatus:
        with self._lock:
            current = next(iter(self._open), None)
        return RecorderStatus(
            recording=current is not None,
            root=str(self.settings.root),
            episodes_written=self.background.written,
            episode=current,
            dropped=dropped,
            malformed=malformed,
        )

    def close(self, timeout: float = 1.5) -> bool:
        """Finish running episodes' logs as incomplete and let the writer finish within
        ``timeout`` s; ``False`` if it is still writing (what it could not finish is rebuilt
        from the raw log at the next start)."""
        with self._lock:
            for episode_id, entry in list(self._open.items()):
                ended = entry.buffer.ended
                self._finish(episode_id, entry, complete=ended)
        if self.background.close(timeout):
            return True
        log.warning(
            "dataset writer still busy at exit: the episode will be rebuilt from "
            "its raw log at the next start"
        )
        return False
