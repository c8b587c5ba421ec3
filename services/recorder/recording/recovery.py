"""Startup recovery: finish what a killed recorder left in the raw-log folder.

* ``<id>.mcap`` (episode ended, log complete) whose episode is not in the dataset: the
  recorder died while writing the dataset; the episode is rebuilt from the log.
* ``<id>.mcap.part`` (recorder killed while the episode ran): if the log holds the episode's
  end event (synced to disk as soon as it arrives) the episode is recovered (log rewritten
  complete, then rebuilt); otherwise it is discarded with a log line and renamed
  ``<id>.mcap.discarded`` (kept for forensics). Never half-written: a kill during recovery
  leaves the ``.part`` as it was.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from bivla.codec import decode
from bivla.errors import DecodeError
from bivla.messages import Event, Frame, JointSample
from services.recorder.episode.buffer import EpisodeBuffer, EpisodeInfo
from services.recorder.recording import rawlog
from services.recorder.storage import fsync_dir, storage_errors

log = logging.getLogger(__name__)
DISCARDED = ".mcap.discarded"
STAGING = ".recovering"
"""Sub-folder of the raw logs where a recovered log is rebuilt before it is renamed."""


def episode_id_of(messages: list[rawlog.LoggedMessage]) -> str | None:
    for logged in messages:
        try:
            message = decode(logged.payload)
        except DecodeError:
            continue
        if isinstance(message, JointSample | Frame | Event) and message.episode:
            return message.episode
    return None


def buffer_from_log(messages: list[rawlog.LoggedMessage]) -> EpisodeBuffer | None:
    """Rebuild an episode's buffer from its logged messages (``None``: no episode id)."""
    episode_id = episode_id_of(messages)
    if episode_id is None:
        return None
    buffer = EpisodeBuffer(EpisodeInfo(episode_id))
    for logged in messages:
        try:
            message = decode(logged.payload)
        except DecodeError:
            continue
        if isinstance(message, JointSample | Frame | Event) and message.episode == episode_id:
            buffer.add(message, 0.0)
    return buffer


@dataclass
class Recovered:
    """What recovery found: episodes to (re)write to the dataset, and discarded logs."""

    to_write: list[EpisodeBuffer]
    discarded: list[Path]


def _rewrite_complete(folder: Path, part: Path, buffer: EpisodeBuffer, messages, compression: str
                      ) -> None:  # fmt: skip
    """Write ``messages`` as the complete ``<id>.mcap`` beside ``part``, then delete ``part``.

    The new log is built in :data:`STAGING` and renamed into place, so a crash at any moment
    leaves either the untouched ``.part`` (recovered again at the next start) or the complete
    log; both at once only repeat this rewrite.
    """
    staging = folder / STAGING
    out = rawlog.EpisodeLog(staging, buffer.info.episode_id, compression)
    for m in messages:
        out.write(m.topic, m.message_type, m.payload, m.log_time, m.publish_time)
    done = out.close(complete=True, outcome=buffer.info.outcome)
    with storage_errors(part):
        os.replace(done, folder / done.name)
        fsync_dir(folder)
        part.unlink()


def _settle_partial(folder: Path, path: Path, compression: str) -> Path | None:
    """Finish a ``.part`` log: rewrite it complete if its episode ended (returns ``None``),
    else rename it ``.mcap.discarded`` with a log line (returns the new path)."""
    messages, _ = rawlog.read_log(path)
    buffer = buffer_from_log(messages)
    if buffer is not None and buffer.ended:
        log.warning("recovering episode %s from its partial log %s", buffer.info.episode_id, path)
        _rewrite_complete(folder, path, buffer, messages, compression)
        return None
    target = path.with_name(path.name[: -len(rawlog.PART)] + DISCARDED)
    with storage_errors(path):
        os.replace(path, target)
    log.warning(
        "discarding partial episode %s: the recorder stopped before it ended "
        "(%d messages kept in %s)",
        buffer.info.episode_id if buffer else "?",
        len(messages),
        target,
    )
    return target


def _unwritten(path: Path, in_dataset: Collection[str]) -> EpisodeBuffer | None:
    """The episode of a complete log, when it is not in the dataset."""
    buffer = buffer_from_log(rawlog.read_log(path)[0])
    if buffer is None or buffer.info.episode_id in in_dataset:
        return None
    log.warning(
        "episode %s is logged but not in the dataset: rebuilding it from %s",
        buffer.info.episode_id,
        path,
    )
    return buffer


def recover(
    folder: Path,
    in_dataset: Collection[str],
    compression: str = "zstd",
    only_success: bool = False,
) -> Recovered:
    """Scan ``folder`` (the raw logs) and sort out what a previous run left unfinished.
    With ``only_success``, complete logs of failed episodes are left alone (never in the
    dataset by choice).

    Raises:
        StorageError: a log cannot be read or renamed.
    """
    result = Recovered([], [])
    for path in rawlog.iter_logs(folder, rawlog.PART):
        discarded = _settle_partial(folder, path, compression)
        if discarded is not None:
            result.discarded.append(discarded)
    written = {rawlog.log_name(episode_id) for episode_id in in_dataset}
    for path in rawlog.iter_logs(folder, rawlog.DONE):
        if path.name.endswith(rawlog.INCOMPLETE) or path.name[: -len(rawlog.DONE)] in written:
            continue
        if only_success and rawlog.log_outcome(path) != "success":
            continue
        buffer = _unwritten(path, in_dataset)
        if buffer is not None:
            result.to_write.append(buffer)
    return result
