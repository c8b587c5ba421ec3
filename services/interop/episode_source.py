"""One episode's streams, read from a raw log or from a dataset, for the viewers.

A raw log (``ROOT/raw/<id>.mcap``) gives the 1 kHz joints, every camera frame as published and
every event. A dataset episode gives its 1 kHz record (``joints_1khz/``), its videos (decoded,
frame ``i`` at ``start_time + i / fps``) and its events: those of the raw log when it lies beside
the dataset (``ROOT/raw`` or ``ROOT/../raw``), else the start and end facts of its meta row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bivla.codec import decode
from bivla.errors import DecodeError
from bivla.messages import Event, Frame, FrameEncoding, JointSample
from services.interop.events import Severity, event_text, severity
from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset
from services.recorder.dataset.video import decode_video
from services.recorder.episode.buffer import EpisodeBuffer, EpisodeInfo, JointRecord
from services.recorder.episode.images import frame_to_rgb, rgb_to_jpeg
from services.recorder.errors import DatasetError
from services.recorder.recording.rawlog import log_name, read_log


@dataclass(frozen=True)
class LogLine:
    """An event as text at simulation time ``time`` (s)."""

    time: float
    text: str
    severity: Severity


@dataclass
class EpisodeStreams:
    """What a viewer shows of one episode.

    Attributes:
        name: episode id.
        joints: the 1 kHz record (``time`` (N,) s; ``leader``, ``follower`` (N, 15) in
            ``STATE_NAMES`` order).
        images: per camera, ``(times (F,) s, JPEG bytes of each frame)``.
        events: the events in time order.
        facts: task, condition, seed, instruction, mode, outcome.
    """

    name: str
    joints: JointRecord
    images: dict[str, tuple[np.ndarray, list[bytes]]] = field(default_factory=dict)
    events: list[LogLine] = field(default_factory=list)
    facts: dict[str, Any] = field(default_factory=dict)


def _jpeg(frame: Frame) -> bytes:
    return frame.data if frame.encoding is FrameEncoding.JPEG else rgb_to_jpeg(frame_to_rgb(frame))


def _log_lines(events: list[Event]) -> list[LogLine]:
    lines = [LogLine(e.time, event_text(e), severity(e)) for e in events]
    return sorted(lines, key=lambda line: line.time)


def _read_raw(path: Path) -> tuple[EpisodeBuffer, list[Event]]:
    logged, _ = read_log(path)
    buffer = EpisodeBuffer(EpisodeInfo(path.name.split(".")[0]))
    events: list[Event] = []
    for item in logged:
        try:
            message = decode(item.payload)
        except DecodeError:
            continue  # the recorder logs payloads as received; a bad one is not shown
        if isinstance(message, Event) and not buffer.ended:  # not the next episode's reset
            events.append(message)
            if message.episode is not None:
                buffer.info.episode_id = message.episode
        if isinstance(message, JointSample | Frame | Event):
            buffer.add(message, 0.0)
    return buffer, events


def from_raw_log(path: Path) -> EpisodeStreams:
    """The streams of a raw episode log (``.mcap``, ``.incomplete.mcap`` or ``.mcap.part``).

    Raises:
        StorageError: the file cannot be read.
        DatasetError: it holds no joint sample.
    """
    buffer, events = _read_raw(path)
    if not buffer.joints:
        raise DatasetError(f"{path} holds no joint sample: not an episode log")
    images = {
        camera: (np.array([f.time for f in frames]), [_jpeg(f) for f in frames])
        for camera, frames in buffer.sorted_frames().items()
    }
    info = buffer.info
    facts = {k: getattr(info, k) for k in ("task", "condition", "seed", "instruction", "mode")}
    facts["outcome"] = info.outcome
    return EpisodeStreams(info.episode_id, buffer.joint_record(), images, _log_lines(events), facts)


def _row_events(row: dict[str, Any], end_time: float) -> list[LogLine]:
    start = " ".join(f"{k}={row.get(k)}" for k in ("task_name", "condition", "seed", "mode"))
    outcome = row.get("outcome")
    level = Severity.INFO if outcome == "success" else Severity.WARNING
    return [
        LogLine(float(row["start_time"]), f"episode_started {start}", Severity.INFO),
        LogLine(end_time, f"episode_ended outcome={outcome}", level),
    ]


def _raw_beside(root: Path, episode_id: str) -> Path | None:
    for folder in (root / "raw", root.parent / "raw"):
        path = folder / f"{log_name(episode_id)}.mcap"
        if path.is_file():
            return path
    return None


def from_dataset(root: Path, episode_index: int) -> EpisodeStreams:
    """The streams of episode ``episode_index`` of a dataset.

    Raises:
        DatasetError: the folder is not a dataset, has no such episode, or a file is unreadable.
    """
    ds = Dataset(root)
    rows = {int(e["episode_index"]): e for e in ds.episodes}
    if episode_index not in rows:
        raise DatasetError(
            f"{root} has no episode {episode_index} (episodes: {sorted(rows) or 'none'})"
        )
    row = rows[episode_index]
    joints = ds.joints_1khz(row).joints
    images = {}
    for key, camera in layout.CAMERA_OF.items():
        frames = decode_video(ds.video_path(row, key))
        times = float(row["start_time"]) + np.arange(len(frames)) / ds.fps
        images[camera] = (times, [rgb_to_jpeg(frame) for frame in frames])
    episode_id = str(row.get("episode_id", episode_index))
    raw = _raw_beside(root, episode_id)
    end = float(joints.time[-1]) if len(joints) else float(row["start_time"])
    events = _log_lines(_read_raw(raw)[1]) if raw is not None else _row_events(row, end)
    facts = {k: row.get(k) for k in ("task_name", "condition", "seed", "mode", "outcome")}
    facts["instruction"] = (row.get("tasks") or [""])[0]
    return EpisodeStreams(episode_id, joints, images, events, facts)
