"""Raw episode logs and datasets for the export and view tests, from the recorder's synthetic
episode (``tests/rec_synthetic.py``: 1 kHz joints, 100 Hz JPEG frames, events)."""

from __future__ import annotations

from pathlib import Path

from rec_helpers import write_dataset
from rec_synthetic import episode_stream

from bivla import keys
from bivla.codec import encode
from bivla.messages import Event, Heartbeat, Message
from services.recorder.recording import rawlog

__all__ = ["raw_log", "write_dataset"]


def raw_log(folder: Path, episode: str = "ep0", ticks: int = 300) -> tuple[Path, list]:
    """A complete raw log of a synthetic episode, plus one undecodable payload and one message
    with no Foxglove form; returns its path and the ``(key, message)`` pairs of the episode."""
    log = rawlog.EpisodeLog(folder, episode, chunk_kb=16)
    sent: list[tuple[str, Message]] = []
    for key, message in episode_stream(episode, 1000, ticks):
        log.write(key, message.TYPE, encode(message), 0, round(message.time * 1e9))
        sent.append((key, message))
    last = round(sent[-1][1].time * 1e9)
    log.write(keys.events(), "event", b"\xc1 not msgpack", 0, last)
    beat = Heartbeat(service="robot", instance="omx0", pid=1, seq=1, wall_time=0.0)
    log.write(keys.heartbeat("robot"), beat.TYPE, encode(beat), 0, last)
    return log.close(complete=True, outcome="success"), sent


def events_of(sent: list[tuple[str, Message]]) -> list[Event]:
    return [m for _, m in sent if isinstance(m, Event)]
