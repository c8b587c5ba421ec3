"""Pacing of the 1 kHz loop and its statistics (period, lateness, overruns, miss runs).

``realtime``: tick ``k`` is due at ``t0 + k * period`` on the monotonic clock. The timer sleeps
until ``spin_margin`` before the deadline (``time.sleep`` alone overshoots by up to ms), then
busy-waits to the deadline. The default margin is the whole period, i.e. the loop never sleeps
and owns a core, as a real-time loop should: on the 2-core VM a tick that follows a sleep costs
about twice as much (cache-cold, the vCPU woken) and the late ticks come from those.
Deadlines never drift: a late tick starts at once and the next one is still due on the grid;
after ``resync_after`` behind, the grid restarts from now (counted).
``lockstep``: no waiting at all (as fast as the CPU allows); lateness is then not meaningful.

Lateness of a tick = start time - deadline, s. A *miss* is a tick later than ``miss_threshold``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Final

import numpy as np

from services.controller.errors import LoopError

DEFAULT_SPIN_MARGIN: Final = 0.001
"""Busy-wait before each deadline, s: one full period (never sleep). Measured with
``bivla teleop --bench-loop 30 --clock realtime``: 0.3 ms margin -> p99 lateness 827 us, 1.4 % of
ticks late, work 356 us/tick; full period -> p99 1.9 us, 0.04 % late, work 182 us/tick."""


class ClockMode(StrEnum):
    """How the loop is paced."""

    REALTIME = "realtime"
    LOCKSTEP = "lockstep"


@dataclass(frozen=True)
class LoopStats:
    """Summary of a run of ticks; times in s unless the name says us."""

    ticks: int
    elapsed: float
    period_mean: float
    period_max: float
    lateness_median_us: float
    lateness_p99_us: float
    lateness_max_us: float
    late_share: float
    longest_miss_run: int
    overruns: int
    resyncs: int
    work_mean_us: float
    work_p99_us: float
    speed: float
    """Simulated time per wall time (x realtime)."""

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def set_fifo_priority(priority: int) -> None:
    """Run this process under ``SCHED_FIFO`` at ``priority`` (1-99), as a real-time loop on a
    shared Linux machine should; needs root or ``CAP_SYS_NICE``. Raises :class:`LoopError`."""
    if not 1 <= priority <= 99:
        raise LoopError(f"SCHED_FIFO priority must be 1..99, got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, AttributeError, OSError) as exc:
        raise LoopError(f"cannot switch to SCHED_FIFO {priority}: {exc}") from exc


def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    padded = np.concatenate(([0], mask.astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[::2]).max())


class LoopTimer:
    """Paces ticks and records start and end times of each.

    Args:
        mode: ``realtime`` or ``lockstep``.
        period: tick period, s (1 ms for 1 kHz).
        capacity: ticks of history kept for the statistics (older ones are dropped).
        spin_margin: busy-wait this long before each deadline, s (>= ``period``: never sleep).
        miss_threshold: lateness that counts as a miss, s.
        resync_after: restart the deadline grid when this far behind, s.
    """

    def __init__(
        self,
        mode: ClockMode | str = ClockMode.REALTIME,
        period: float = 0.001,
        capacity: int = 600_000,
        spin_margin: float = DEFAULT_SPIN_MARGIN,
        miss_threshold: float = 0.0005,
        resync_after: float = 0.05,
    ) -> None:
        try:
            self.mode = ClockMode(mode)
        except ValueError as exc:
            raise LoopError(f"unknown clock mode {mode!r}; use realtime or lockstep") from exc
        if not period > 0.0 or capacity < 1:
            raise LoopError("period must be > 0 and capacity >= 1")
        self.period, self.capacity = period, capacity
        self.spin_margin, self.miss_threshold = spin_margin, miss_threshold
        self.resync_after = resync_after
        # np.full writes every page now: np.zeros maps them lazily, and the first write to a
        # page (every 512 ticks per array) was a page fault in the middle of a tick.
        self._start, self._late, self._end = (np.full(capacity, 0.0) for _ in range(3))
        self.ticks = 0
        self.resyncs = 0
        self._t0 = self._deadline = 0.0

    def start(self) -> None:
        """Begin a run: the first tick is due now."""
        self.ticks = self.resyncs = 0
        self._t0 = self._deadline = time.perf_counter()

    def wait(self) -> float:
        """Block until the next tick is due (realtime) and mark its start; return the start time."""
        if self.mode is ClockMode.REALTIME:
            deadline = self._deadline
            remaining = deadline - time.perf_counter() - self.spin_margin
            if remaining > 0.0:
                time.sleep(remaining)
            now = time.perf_counter()
            while now < deadline:
                now = time.perf_counter()
            if now - deadline > self.resync_after:
                self.resyncs += 1
                self._deadline = now
                deadline = now
            self._deadline += self.period
        else:
            now = deadline = time.perf_counter()
        i = self.ticks % self.capacity
        self._start[i], self._late[i] = now, now - deadline
        return now

    def done(self) -> None:
        """Mark the end of the present tick's work."""
        self._end[self.ticks % self.capacity] = time.perf_counter()
        self.ticks += 1

    def stats(self, sim_period: float | None = None) -> LoopStats:
        """Statistics over the kept history; ``sim_period`` (s/tick) sets the speed figure."""
        n = min(self.ticks, self.capacity)
        if n == 0:
            raise LoopError("no ticks recorded yet")
        order = np.arange(self.ticks - n, self.ticks) % self.capacity
        start, late, end = self._start[order], self._late[order], self._end[order]
        periods = np.diff(start) if n > 1 else np.array([self.period])
        work = end - start
        elapsed = float(end[-1] - start[0])
        miss = late > self.miss_threshold
        dt = self.period if sim_period is None else sim_period
        return LoopStats(
            ticks=n,
            elapsed=elapsed,
            period_mean=float(periods.mean()),
            period_max=float(periods.max()),
            lateness_median_us=float(np.median(late) * 1e6),
            lateness_p99_us=float(np.percentile(late, 99) * 1e6),
            lateness_max_us=float(late.max() * 1e6),
            late_share=float(miss.mean()),
            longest_miss_run=_longest_run(miss),
            overruns=int((work > self.period).sum()),
            resyncs=self.resyncs,
            work_mean_us=float(work.mean() * 1e6),
            work_p99_us=float(np.percentile(work, 99) * 1e6),
            speed=n * dt / elapsed if elapsed > 0 else float("inf"),
        )
