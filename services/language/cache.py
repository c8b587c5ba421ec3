"""A thread-safe LRU cache of embeddings by text (pure: no zenoh, no torch)."""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass

import numpy as np


@dataclass
class CacheStats:
    """Counters since start. hits/misses: lookups; evictions: entries pushed out."""

    hits: int = 0
    misses: int = 0
    evictions: int = 0


class EmbeddingCache:
    """Keeps the ``capacity`` most recently used ``text -> (D,) float32`` vectors.

    Stored vectors are read-only copies, so a caller cannot change a cached value.
    ``capacity`` 0 disables caching (every lookup misses).
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 0:
            raise ValueError(f"cache capacity must be >= 0, got {capacity}")
        self.capacity = capacity
        self.stats = CacheStats()
        self._items: collections.OrderedDict[str, np.ndarray] = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, text: str) -> np.ndarray | None:
        """The cached ``(D,)`` vector of ``text`` (marked most recent), or ``None``."""
        with self._lock:
            vector = self._items.get(text)
            if vector is None:
                self.stats.misses += 1
                return None
            self._items.move_to_end(text)
            self.stats.hits += 1
            return vector

    def put(self, text: str, vector: np.ndarray) -> None:
        """Store ``vector`` ``(D,)`` for ``text``, evicting the least recently used entry."""
        if self.capacity == 0:
            return
        frozen = np.array(vector, dtype=np.float32, copy=True)
        frozen.flags.writeable = False
        with self._lock:
            self._items[text] = frozen
            self._items.move_to_end(text)
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)
                self.stats.evictions += 1

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, text: object) -> bool:
        return text in self._items
