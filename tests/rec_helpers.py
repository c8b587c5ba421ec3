"""Build recorder inputs in memory from the synthetic stream (no network)."""

from __future__ import annotations

from pathlib import Path

from rec_synthetic import episode_stream

from services.recorder.dataset.writer import DatasetWriter
from services.recorder.episode.align import AlignedEpisode, align
from services.recorder.episode.buffer import EpisodeBuffer, EpisodeInfo

CONDITIONS = ("up", "down", "up")
TICKS = 600
"""0.6 s of sim time per test episode: 600 joint samples, 60 frames per camera."""


def start_tick(number: int) -> int:
    return 5000 + number * 3000


def buffer(number: int, condition: str = "up", ticks: int = TICKS) -> EpisodeBuffer:
    result = EpisodeBuffer(EpisodeInfo(f"ep{number}"))
    for _, message in episode_stream(f"ep{number}", start_tick(number), ticks, condition):
        result.add(message, 0.0)
    return result


def aligned(number: int, condition: str = "up", ticks: int = TICKS) -> AlignedEpisode:
    b = buffer(number, condition, ticks)
    return align(b.info, b.joint_record(), b.sorted_frames())


def write_dataset(root: Path, conditions=CONDITIONS, ticks: int = TICKS) -> Path:
    writer = DatasetWriter(root)
    for number, condition in enumerate(conditions):
        writer.append(aligned(number, condition, ticks))
    return root
