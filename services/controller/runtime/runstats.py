"""A robot run's figures as JSON: loop timing, publishing, chunk round trips (for benchmarks)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from services.controller.runtime.looptimer import LoopStats
from services.controller.runtime.oscounters import ThreadCounters


def percentiles(values: list[float] | np.ndarray) -> dict[str, float | int | None]:
    """count, median, p99 and max of ``values`` (``None`` when empty)."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {"count": 0, "median": None, "p99": None, "max": None}
    return {
        "count": int(array.size),
        "median": float(np.median(array)),
        "p99": float(np.percentile(array, 99)),
        "max": float(array.max()),
    }


def run_stats(
    loop: LoopStats,
    published: int,
    dropped: int,
    round_trips_ms: list[float],
    policy_failures: int,
    watchdog_holds: int,
    episodes: int,
    loop_thread: ThreadCounters | None = None,
) -> dict[str, Any]:
    return {
        "loop": loop.as_dict(),
        "loop_thread": None if loop_thread is None else loop_thread.as_dict(),
        "published": published,
        "outbox_dropped": dropped,
        "chunk_round_trip_ms": percentiles(round_trips_ms),
        "policy_failures": policy_failures,
        "watchdog_holds": watchdog_holds,
        "episodes": episodes,
    }


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    tmp.replace(path)
