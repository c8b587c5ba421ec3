"""A bounded hand-off between a Zenoh callback thread and a worker thread (no zenoh import).

Zenoh runs callbacks on its own threads and a slow callback starves the whole session
(DESIGN section 7), so callbacks only push into an :class:`Inbox` and a worker does the work.
"""

from __future__ import annotations

import collections
import enum
import threading
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")


class Overflow(enum.Enum):
    """What a full inbox does with a new item."""

    DROP_OLDEST = "drop_oldest"  # streams: fresh data matters more than old data
    REJECT_NEW = "reject_new"  # queries: the caller gets a 'busy' reply instead


@dataclass
class InboxStats:
    """Counters of an inbox and its worker (read from any thread; int updates are atomic).

    Attributes:
        received: items pushed (including dropped ones).
        delivered: items the handler processed without error.
        dropped: items lost because the inbox was full.
        malformed: payloads that failed to decode and were skipped.
        failed: items whose handler raised.
    """

    received: int = 0
    delivered: int = 0
    dropped: int = 0
    malformed: int = 0
    failed: int = 0


class Inbox(Generic[T]):
    """A thread-safe bounded FIFO with an overflow policy and a close signal."""

    def __init__(self, capacity: int, overflow: Overflow = Overflow.DROP_OLDEST) -> None:
        if capacity < 1:
            raise ValueError(f"inbox capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.overflow = overflow
        self.stats = InboxStats()
        self._items: collections.deque[T] = collections.deque()
        self._ready = threading.Condition()
        self._closed = False

    def push(self, item: T) -> bool:
        """Add an item; ``False`` when it (REJECT_NEW) or the oldest (DROP_OLDEST) was dropped."""
        with self._ready:
            if self._closed:
                return False  # arrived while shutting down: not received, not a drop
            self.stats.received += 1
            kept = True
            if len(self._items) >= self.capacity:
                self.stats.dropped += 1
                if self.overflow is Overflow.REJECT_NEW:
                    return False
                self._items.popleft()
                kept = False
            self._items.append(item)
            self._ready.notify()
            return kept

    def pop(self, timeout: float | None = None) -> T | None:
        """The oldest item, waiting up to ``timeout`` s; ``None`` on timeout or once closed
        and empty."""
        with self._ready:
            if not self._items and not self._closed:
                self._ready.wait(timeout)
            return self._items.popleft() if self._items else None

    def close(self) -> None:
        """Stop accepting items and wake waiters; queued items can still be popped (drained)."""
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._items)
