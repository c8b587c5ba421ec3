"""The language service's handlers as pure logic: requests in, messages out (no zenoh).

:mod:`services.language.main` wires these to the Zenoh queryable.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bivla.messages import EmbedReply, EmbedRequest
from services.language.cache import EmbeddingCache
from services.language.encoders import Encoder
from services.language.validation import TextLimits, check_texts

log = logging.getLogger(__name__)
WARM_UP_TEXT = "put the ball in the upper box"


@dataclass
class ServiceStats:
    """Counters since start: requests answered, texts encoded (cache misses)."""

    requests: int = 0
    encoded: int = 0


class LanguageService:
    """Embeds texts with one encoder, through an LRU cache, under the input rules.

    Args:
        encoder: a loaded encoder (model loading happens before, once).
        cache: the embedding cache (its capacity may be 0).
        limits: input rules.
    """

    def __init__(self, encoder: Encoder, cache: EmbeddingCache, limits: TextLimits) -> None:
        self.encoder = encoder
        self.cache = cache
        self.limits = limits
        self.stats = ServiceStats()
        self._stats_lock = threading.Lock()

    def warm_up(self) -> float:
        """Run the encoder once (not cached), so the first real request is not the slow one.

        Returns: the time it took, ms.
        """
        start = time.perf_counter()
        self.encoder.encode([WARM_UP_TEXT])
        return (time.perf_counter() - start) * 1e3

    def embed_texts(self, texts: Sequence[str]) -> tuple[np.ndarray, float]:
        """Unit vectors ``(N, D)`` float32 of already validated ``texts``, and the time spent
        encoding the uncached ones, ms. Duplicates in one request are encoded once."""
        vectors: dict[str, np.ndarray] = {}
        for text in texts:
            cached = self.cache.get(text)
            if cached is not None:
                vectors[text] = cached
        missing = list(dict.fromkeys(t for t in texts if t not in vectors))
        compute_ms = 0.0
        if missing:
            start = time.perf_counter()
            fresh = self.encoder.encode(missing)
            compute_ms = (time.perf_counter() - start) * 1e3
            for text, vector in zip(missing, fresh, strict=True):
                self.cache.put(text, vector)
                vectors[text] = vector
            with self._stats_lock:
                self.stats.encoded += len(missing)
        return np.stack([vectors[t] for t in texts]).astype(np.float32), compute_ms

    def embed(self, request: EmbedRequest) -> EmbedReply:
        """Answer a ``bivla/language/embed`` query.

        Raises:
            InvalidTextError: a text breaks the input rules (nothing is encoded).
        """
        texts = check_texts(request.texts, self.limits)
        vectors, compute_ms = self.embed_texts(texts)
        with self._stats_lock:
            self.stats.requests += 1
        return EmbedReply(
            vectors=vectors, encoder=self.encoder.name, dim=self.encoder.dim, compute_ms=compute_ms
        )
