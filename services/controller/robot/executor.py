"""The chunk executor: turns the policy's 100 Hz action chunks into a 1 kHz leader reference.

Pure logic (no zenoh, no simulator). Times are simulation seconds since the episode started.
A chunk answered for an observation at time ``t`` holds rows for ``t + dt, t + 2 dt, ...``; each
row is a leader state ``(3, 5)`` (angle, velocity, torque). The executor

* keeps the rows of the latest chunks on a grid of 100 Hz slots,
* interpolates linearly between slots to give the reference at any 1 kHz tick,
* says when to ask for the next chunk: fewer than ``requery_s`` of future targets left, or
  fewer than ``latency_factor`` times the slowest recent round trip (in sim time: zero in
  lockstep, so there only ``requery_s`` counts), so a slow policy is asked early enough,
* optionally merges overlapping chunks with ACT's temporal ensembling (weights
  ``exp(-m * i)``, ``i = 0`` for the oldest prediction of a slot, as in ACT),
* reports itself stale when no fresh chunk arrived for ``stale_timeout_s`` or the targets ran
  out, so the robot can hold the follower (the watchdog).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from bivla.errors import ConfigError
from bivla.joints import N_JOINTS, STATE_DIM
from services.controller.errors import ChunkRefused


@dataclass(frozen=True)
class ExecutorConfig:
    """Settings of the chunk executor.

    Attributes:
        requery_s: ask for the next chunk when less than this many seconds of targets are left
            (at most :data:`MAX_REQUERY_FRACTION` of a chunk: a policy with short chunks is not
            asked every tick).
        stale_timeout_s: no chunk for this long (s) while running -> stale (hold).
        ensemble: merge overlapping chunks with temporal ensembling (else newest chunk wins).
        ensemble_m: ACT's ``m`` in ``exp(-m * i)``; larger trusts older predictions more.
        latency_factor: also ask when fewer than this many times the slowest of the last
            :data:`LATENCY_WINDOW` round trips (request -> chunk, sim s) of targets are left
            (capped at the chunk's length). 0 turns it off.
        control_period_s: the robot's control period, s; a chunk's ``dt`` must be a whole
            number of them.
        max_rows: most rows a chunk may hold (a longer one is refused: it would cost memory
            and time to store, for targets far beyond the next re-query).

    The defaults (a new chunk every 0.1 s of a 0.5 s chunk, merged by ensembling) were chosen
    by ``bivla eval``: services/controller/README.md, *Tuning the executor*.
    """

    requery_s: float = 0.4
    stale_timeout_s: float = 1.0
    ensemble: bool = True
    ensemble_m: float = 0.01
    latency_factor: float = 1.5
    control_period_s: float = 0.001
    max_rows: int = 1000

    def validate(self) -> ExecutorConfig:
        for name in ("requery_s", "stale_timeout_s", "control_period_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"executor {name}={getattr(self, name)!r}: must be > 0 s")
        if self.max_rows < 1:
            raise ConfigError(f"executor max_rows={self.max_rows!r}: must be >= 1")
        for name in ("ensemble_m", "latency_factor"):
            if getattr(self, name) < 0:
                raise ConfigError(f"executor {name}={getattr(self, name)!r}: must be >= 0")
        return self


LATENCY_WINDOW = 10
"""Round trips remembered for the latency-aware re-query."""
MAX_REQUERY_FRACTION = 0.8
"""``requery_s`` is capped at this share of the last chunk's length: 0.5 s chunks can be
re-asked every 0.1 s (what temporal ensembling needs), never every tick."""
MAX_DT: Final = 1.0
"""Longest time between a chunk's rows, s: a slower "policy" is a broken one."""


class ChunkExecutor:
    """Schedules chunk requests and serves the interpolated leader reference."""

    def __init__(self, config: ExecutorConfig | None = None) -> None:
        self.config = (config or ExecutorConfig()).validate()
        self._dt: float | None = None
        self._slots: dict[int, list[np.ndarray]] = {}
        self._merged: dict[int, np.ndarray] = {}  # ensembled value per slot, until it changes
        # The slots are contiguous, from _first to _last (None: no slot): the per-tick calls
        # read these two, never every slot.
        self._first: int | None = None
        self._last: int | None = None
        self._last_arrival: float | None = None
        self._in_flight: bool = False
        self._chunk_s: float | None = None
        self._requested_at: float | None = None
        self._latencies: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)
        self.chunks_received = 0

    def reset(self) -> None:
        """Forget every target (a new episode)."""
        self.__init__(self.config)  # type: ignore[misc]

    @property
    def in_flight(self) -> bool:
        return self._in_flight

    def mark_requested(self, now: float | None = None) -> None:
        """A request was sent at ``now`` (s); no other until its chunk (or
        :meth:`request_failed`) arrives."""
        self._in_flight = True
        self._requested_at = now

    def request_failed(self) -> None:
        self._in_flight = False

    def add_chunk(self, time: float, dt: float, actions: np.ndarray, now: float) -> None:
        """Store a chunk answered for an observation at ``time`` (s); ``actions`` is ``(k, 15)``
        with ``1 <= k <= max_rows``, one row every ``dt`` s.

        Rows whose slot already lies in the past of ``now`` are kept for interpolation only.

        Raises:
            ChunkRefused: the chunk cannot be used (see :meth:`check_chunk`); nothing changed.
        """
        self.check_chunk(time, dt, actions)
        if self._dt is None:
            self._dt = dt
        self._store(round(time / dt) + 1, actions)
        self._drop_old(now)
        if self._in_flight and self._requested_at is not None:
            self._latencies.append(max(0.0, now - self._requested_at))
        self._last_arrival = now
        self._in_flight = False
        self._chunk_s = len(actions) * dt
        self.chunks_received += 1

    def check_chunk(self, time: float, dt: float, actions: np.ndarray) -> None:
        """Raise :class:`ChunkRefused` unless a chunk can be used: ``dt`` positive, at most
        :data:`MAX_DT`, a whole number of control periods and the episode's ``dt`` once one
        was accepted; ``time`` finite; ``actions`` a finite ``(k, 15)`` array, ``1 <= k <=
        max_rows``."""
        self._check_dt(dt)
        if not math.isfinite(time) or not math.isfinite(time / dt):
            raise ChunkRefused(f"chunk time {time!r} s is not a finite number of rows of {dt:g} s")
        shape = getattr(actions, "shape", None)
        if not isinstance(actions, np.ndarray) or actions.ndim != 2 or shape[1] != STATE_DIM:
            raise ChunkRefused(f"chunk actions of shape {shape}: expected (k, {STATE_DIM})")
        if not 1 <= len(actions) <= self.config.max_rows:
            raise ChunkRefused(
                f"chunk of {len(actions)} rows: 1 to {self.config.max_rows} are accepted"
                " (the robot's max_chunk_rows)"
            )
        if not np.isfinite(actions).all():
            raise ChunkRefused("chunk actions hold NaN or infinite values")

    def _check_dt(self, dt: float) -> None:
        if not (math.isfinite(dt) and 0 < dt <= MAX_DT):
            raise ChunkRefused(f"chunk dt {dt!r} s: must be finite, > 0 and <= {MAX_DT:g} s")
        period = self.config.control_period_s
        periods = dt / period
        if round(periods) < 1 or abs(periods - round(periods)) > 1e-6 * periods:
            raise ChunkRefused(
                f"chunk dt {dt:g} s is not a whole number of {period * 1e3:g} ms control periods"
            )
        if self._dt is not None and not math.isclose(dt, self._dt, rel_tol=1e-6):
            raise ChunkRefused(f"chunk dt {dt:g} s differs from the episode's {self._dt:g} s")

    def _store(self, first: int, actions: np.ndarray) -> None:
        """Put ``actions`` (``(k, 15)``) into slots ``first .. first + k - 1``. Without
        ensembling they replace the future of the older chunks; an older run of slots that
        would leave a gap (or lie wholly after the new one) is dropped: slots stay contiguous."""
        last = first + len(actions) - 1
        if not self.config.ensemble:
            self._keep(self._first, first - 1)
        if self._last is not None and (first > self._last + 1 or last < self._first - 1):
            self._keep(None, None)
        for i, row in enumerate(actions):
            self._slots.setdefault(first + i, []).append(row.reshape(3, N_JOINTS))
            self._merged.pop(first + i, None)
        self._first = first if self._first is None else min(self._first, first)
        self._last = last if self._last is None else max(self._last, last)

    def _keep(self, lo: int | None, hi: int | None) -> None:
        """Keep only slots ``lo .. hi`` (``None``: none at all)."""
        if lo is None or hi is None or lo > hi or self._first is None:
            self._slots, self._merged, self._first, self._last = {}, {}, None, None
            return
        if (lo, hi) == (self._first, self._last):
            return
        self._slots = {n: v for n, v in self._slots.items() if lo <= n <= hi}
        self._merged = {n: v for n, v in self._merged.items() if lo <= n <= hi}
        self._first, self._last = max(lo, self._first), min(hi, self._last)
        if self._first > self._last:
            self._keep(None, None)

    def _drop_old(self, now: float) -> None:
        if self._dt is not None and self._first is not None:
            self._keep(max(self._first, math.floor(now / self._dt) - 1), self._last)

    def remaining_s(self, now: float) -> float:
        """Seconds of future targets left after ``now``."""
        if self._last is None or self._dt is None:
            return 0.0
        return max(0.0, self._last * self._dt - now)

    def needs_request(self, now: float) -> bool:
        """True when a chunk should be requested now (none in flight, few targets left)."""
        threshold = self.config.requery_s
        if self._chunk_s is not None:
            threshold = min(threshold, MAX_REQUERY_FRACTION * self._chunk_s)
            if self._latencies:
                slowest = self.config.latency_factor * max(self._latencies)
                threshold = max(threshold, min(slowest, self._chunk_s))
        return not self._in_flight and self.remaining_s(now) < threshold

    @property
    def latencies(self) -> tuple[float, ...]:
        """The last round trips, request -> chunk, in sim s (0 in lockstep)."""
        return tuple(self._latencies)

    def is_stale(self, now: float) -> bool:
        """True when the targets ran out or no chunk arrived within the stale timeout."""
        if self._last_arrival is None:
            return False
        timed_out = now - self._last_arrival > self.config.stale_timeout_s
        return timed_out or self.remaining_s(now) <= 0.0

    def stale_reason(self, now: float) -> str:
        """Why :meth:`is_stale` is true at ``now`` (for the watchdog event)."""
        timeout = self.config.stale_timeout_s
        if self._last_arrival is not None and now - self._last_arrival > timeout:
            return f"no fresh action chunk within {self.config.stale_timeout_s:g} s"
        return "the targets ran out before the next chunk arrived"

    def reference(self, now: float) -> np.ndarray | None:
        """The leader reference ``(3, 5)`` at ``now`` (linear between 100 Hz slots), or ``None``
        before the first chunk."""
        if self._first is None or self._last is None or self._dt is None:
            return None
        # Slots are contiguous (see _store): every slot between the first and the last holds.
        position = now / self._dt
        first, last = self._first, self._last
        lo = min(max(math.floor(position), first), last)
        hi = min(lo + 1, last)
        a, b = self._value(lo), self._value(hi)
        if hi == lo:
            return a
        w = min(max((position - lo) / (hi - lo), 0.0), 1.0)
        return (1.0 - w) * a + w * b

    def _value(self, slot: int) -> np.ndarray:
        predictions = self._slots[slot]
        if len(predictions) == 1 or not self.config.ensemble:
            return predictions[-1]
        merged = self._merged.get(slot)
        if merged is None:  # the 1 kHz loop reads each slot ~20 times: merge it once
            weights = np.exp(-self.config.ensemble_m * np.arange(len(predictions)))
            weights /= weights.sum()
            # np.tensordot(weights, stacked, axes=1) without its Python: the same dot call
            stacked = np.stack(predictions)
            n = len(predictions)
            flat = np.dot(weights.reshape(1, n), stacked.reshape(n, -1))
            merged = self._merged[slot] = flat.reshape(stacked.shape[1:])
        return merged
