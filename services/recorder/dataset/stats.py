"""Feature statistics per episode and aggregated over episodes, in LeRobot v3.0's layout.

Every feature has ``min``, ``max``, ``mean``, ``std``, ``count`` and the quantiles ``q01``,
``q10``, ``q50``, ``q90``, ``q99`` (``lerobot.datasets.compute_stats.DEFAULT_QUANTILES``, which
LeRobot's quantile normalisation reads). Vectors give ``(D,)`` arrays (a scalar feature
``(1,)``); images give ``(3, 1, 1)`` per-channel values in ``[0, 1]``. Per episode the quantiles
are exact (``numpy.quantile``, linear). Aggregation pools means and variances weighted by count;
quantiles cannot be pooled from summaries, so, as lerobot's ``aggregate_feature_stats`` does, the
dataset's ``q01..q50`` are the smallest of the episodes' and ``q90``, ``q99`` the largest (a
conservative envelope, not the pooled quantile).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

Stats = dict[str, np.ndarray]
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_NAMES = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)
STAT_NAMES = ("min", "max", "mean", "std", "count", *QUANTILE_NAMES)


def vector_stats(values: np.ndarray, quantiles: bool = True) -> Stats:
    """Stats of ``values`` ``(N, D)`` over its rows (``quantiles=False``: without the
    quantiles, which cost a sort of every column)."""
    values = np.asarray(values, dtype=np.float64)
    result = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)]),
    }
    if not quantiles:
        return result
    found = np.quantile(values, QUANTILES, axis=0)
    return result | dict(zip(QUANTILE_NAMES, found, strict=True))


def scalar_stats(values: np.ndarray) -> Stats:
    """Stats of a scalar feature ``(N,)`` (``timestamp``, ``frame_index``, ...), each ``(1,)``."""
    return vector_stats(np.asarray(values).reshape(-1, 1))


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
    """Combine per-episode stats into dataset stats (pooled mean and variance; the quantiles'
    envelope, for the quantiles every part has: episodes written before quantiles have none)."""
    counts = np.array([float(p["count"][0]) for p in parts])
    weights = (counts / counts.sum()).reshape(-1, *([1] * parts[0]["mean"].ndim))
    means = np.stack([p["mean"] for p in parts])
    mean = (weights * means).sum(axis=0)
    second = (weights * (np.stack([p["std"] for p in parts]) ** 2 + means**2)).sum(axis=0)
    result = {
        "min": np.min(np.stack([p["min"] for p in parts]), axis=0),
        "max": np.max(np.stack([p["max"] for p in parts]), axis=0),
        "mean": mean,
        "std": np.sqrt(np.maximum(second - mean**2, 0.0)),
        "count": np.array([int(counts.sum())]),
    }
    for name in QUANTILE_NAMES:
        if all(name in p for p in parts):
            envelope = np.min if int(name[1:]) <= 50 else np.max
            result[name] = envelope(np.stack([p[name] for p in parts]), axis=0)
    return result


def to_jsonable(stats: dict[str, Stats]) -> dict[str, dict[str, Any]]:
    return {k: {n: np.asarray(v).tolist() for n, v in s.items()} for k, s in stats.items()}


def from_jsonable(data: dict[str, dict[str, Any]]) -> dict[str, Stats]:
    return {k: {n: np.asarray(v) for n, v in s.items()} for k, s in data.items()}
