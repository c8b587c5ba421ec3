"""Feature statistics (min, max, mean, std, count) per episode and aggregated over episodes.

Vectors give ``(D,)`` arrays; images give ``(3, 1, 1)`` per-channel values in ``[0, 1]`` (the
LeRobot convention). Aggregation pools means and variances weighted by count.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

Stats = dict[str, np.ndarray]
STAT_NAMES = ("min", "max", "mean", "std", "count")


def vector_stats(values: np.ndarray) -> Stats:
    """Stats of ``values`` ``(N, D)`` over its rows."""
    values = np.asarray(values, dtype=np.float64)
    return {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)]),
    }


def image_stats(images: np.ndarray, max_frames: int = 100, stride: int = 4) -> Stats:
    """Per-channel stats of ``images`` ``(F, H, W, 3)`` uint8 scaled to ``[0, 1]``, shapes
    ``(3, 1, 1)``; estimated on at most ``max_frames`` evenly spaced frames, every ``stride``-th
    pixel. ``count`` is the number of frames of the episode."""
    picks = np.linspace(0, len(images) - 1, min(max_frames, len(images))).astype(int)
    pixels = images[picks, ::stride, ::stride].reshape(-1, 3).astype(np.float64) / 255.0
    stats = vector_stats(pixels)
    result = {k: v.reshape(3, 1, 1) for k, v in stats.items() if k != "count"}
    result["count"] = np.array([len(images)])
    return result


def aggregate(parts: Sequence[Stats]) -> Stats:
    """Combine per-episode stats into dataset stats (pooled mean and variance)."""
    counts = np.array([float(p["count"][0]) for p in parts])
    weights = (counts / counts.sum()).reshape(-1, *([1] * parts[0]["mean"].ndim))
    means = np.stack([p["mean"] for p in parts])
    mean = (weights * means).sum(axis=0)
    second = (weights * (np.stack([p["std"] for p in parts]) ** 2 + means**2)).sum(axis=0)
    return {
        "min": np.min(np.stack([p["min"] for p in parts]), axis=0),
        "max": np.max(np.stack([p["max"] for p in parts]), axis=0),
        "mean": mean,
        "std": np.sqrt(np.maximum(second - mean**2, 0.0)),
        "count": np.array([int(counts.sum())]),
    }


def to_jsonable(stats: dict[str, Stats]) -> dict[str, dict[str, Any]]:
    return {k: {n: np.asarray(v).tolist() for n, v in s.items()} for k, s in stats.items()}


def from_jsonable(data: dict[str, dict[str, Any]]) -> dict[str, Stats]:
    return {k: {n: np.asarray(v) for n, v in s.items()} for k, s in data.items()}
