"""OS-level care of the 1 kHz loop thread: niceness, a CPU of its own, no long GC pauses.

Linux applies niceness and CPU affinity per thread, so the loop thread can be favoured and
pinned while the robot's other threads (Zenoh's runtime, the outbox, the policy link) are kept
off its CPU. ``SCHED_FIFO`` is deliberately not used for a loop that spins: the kernel's
real-time throttling (``sched_rt_runtime_us`` = 950000 by default) stalls it for 50 ms every
second (measured: p99 lateness 37.6 ms with ``bivla teleop --fifo 50``).
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import threading
from collections.abc import Iterator

from services.controller.errors import LoopError
from services.controller.runtime.oscounters import ThreadCounters, read_thread_counters

log = logging.getLogger(__name__)


def set_thread_niceness(nice: int) -> None:
    """Give the calling thread the niceness ``nice`` (-20..19). Negative values need root or
    ``CAP_SYS_NICE``. Raises :class:`LoopError`."""
    if not -20 <= nice <= 19:
        raise LoopError(f"niceness must be -20..19, got {nice}")
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError as exc:
        raise LoopError(f"cannot set the loop thread's niceness to {nice}: {exc}") from exc


def pin_thread(cpus: set[int], tid: int = 0) -> None:
    """Run thread ``tid`` (0: the calling one) only on ``cpus``. Raises :class:`LoopError`
    naming the CPUs this process may use."""
    try:
        os.sched_setaffinity(tid, cpus)
    except (OSError, ValueError) as exc:
        have = sorted(os.sched_getaffinity(0))
        raise LoopError(
            f"cannot pin to CPUs {sorted(cpus)} (this process may use {have}): {exc}"
        ) from exc


class LoopThread:
    """Applies ``nice`` and ``cpu`` to the calling thread; :meth:`refresh` moves every other
    thread of the process off ``cpu`` (call it now and then: libraries start threads lazily).
    A refused setting is logged once and the loop runs without it."""

    def __init__(self, nice: int = 0, cpu: int | None = None) -> None:
        self.cpu = cpu
        self._tid = threading.get_native_id()
        self._others = (os.sched_getaffinity(0) - {cpu}) if cpu is not None else set()
        try:
            if nice:
                set_thread_niceness(nice)
            if cpu is not None:
                pin_thread({cpu})
        except LoopError as exc:
            log.warning("%s; the loop runs without it", exc)
            self.cpu = None
        self.refresh()
        self._start_counters = read_thread_counters(self._tid)

    def counters(self) -> ThreadCounters | None:
        """Page faults and context switches of the loop thread since this object was made
        (``None`` where ``/proc`` cannot say); see :mod:`services.controller.runtime.oscounters`."""
        now = read_thread_counters(self._tid)
        if now is None or self._start_counters is None:
            return None
        return now.since(self._start_counters)

    def refresh(self) -> None:
        if self.cpu is None or not self._others:
            return
        for name in os.listdir("/proc/self/task"):
            tid = int(name)
            if tid != self._tid:
                with contextlib.suppress(OSError):  # a thread that just ended
                    os.sched_setaffinity(tid, self._others)


@contextlib.contextmanager
def frozen_heap(enabled: bool = True) -> Iterator[None]:
    """Move the objects alive now out of the collector's reach for the block (``gc.freeze``),
    so a full collection never scans the whole heap in the middle of a tick."""
    if not enabled:
        yield
        return
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
