"""The background writer: aligns finished episodes and appends them to the dataset, off the
thread that receives messages (video encoding takes seconds; 1 kHz samples must keep flowing)."""

from __future__ import annotations

import logging
import queue
import threading

from bivla.errors import BivlaError
from services.recorder.dataset.writer import DatasetWriter
from services.recorder.episode.align import align
from services.recorder.episode.buffer import EpisodeBuffer

log = logging.getLogger(__name__)


class BackgroundWriter:
    """A queue of finished :class:`EpisodeBuffer` s and one thread that writes them.

    Attributes:
        written: episodes appended since start. failed: episodes that could not be written.
        last_error: the last error message (``None`` when none).
    """

    def __init__(self, writer: DatasetWriter, only_success: bool = False) -> None:
        self.writer = writer
        self.only_success = only_success
        self.written = 0
        self.failed = 0
        self.skipped = 0
        self.last_error: str | None = None
        self._queue: queue.Queue[EpisodeBuffer | None] = queue.Queue()
        self._idle = threading.Event()
        self._idle.set()
        self._thread = threading.Thread(target=self._run, name="dataset-writer", daemon=True)
        self._thread.start()

    def submit(self, buffer: EpisodeBuffer) -> None:
        self._idle.clear()
        self._queue.put(buffer)

    @property
    def pending(self) -> int:
        return self._queue.qsize() + (0 if self._idle.is_set() else 1)

    def _run(self) -> None:
        while True:
            buffer = self._queue.get()
            if buffer is None:
                return
            self._write(buffer)
            if self._queue.empty():
                self._idle.set()

    def _write(self, buffer: EpisodeBuffer) -> None:
        info = buffer.info
        if self.only_success and info.outcome != "success":
            self.skipped += 1
            log.info(
                "episode %s ended %s: kept in the raw log only (only_success)",
                info.episode_id,
                info.outcome,
            )
            return
        try:
            aligned = align(info, buffer.joint_record(), buffer.sorted_frames())
            index = self.writer.append(aligned)
        except BivlaError as exc:
            self.failed += 1
            self.last_error = f"episode {info.episode_id}: {exc}"
            log.error("could not write episode %s to the dataset: %s", info.episode_id, exc)
            return
        self.written += 1
        log.info(
            "episode %s (%s, %s) written as dataset episode %d: %d rows, %d joint samples",
            info.episode_id,
            info.condition,
            info.outcome,
            index,
            aligned.length,
            len(aligned.joints),
        )

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until every submitted episode is written; ``False`` on timeout."""
        return self._idle.wait(timeout)

    def close(self, timeout: float) -> bool:
        """Stop after the queued episodes, waiting up to ``timeout`` s; ``False`` if still
        writing (the thread is a daemon: an unfinished episode is rebuilt from its log at the
        next start)."""
        self._queue.put(None)
        self._thread.join(timeout)
        return not self._thread.is_alive()
