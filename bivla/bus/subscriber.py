"""Subscriptions whose work runs on a worker thread, with decode and drop counters."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import zenoh

from bivla.bus.inbox import Inbox, InboxStats, Overflow
from bivla.codec import decode
from bivla.errors import DecodeError
from bivla.messages import Message

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Received(Generic[M]):
    """A decoded message with where and when it arrived.

    Attributes:
        key: the concrete key expression it was published on.
        message: the decoded message.
        received_at: Unix time the zenoh callback saw it, s.
        payload: the bytes as received (for loggers that keep them verbatim).
    """

    key: str
    message: M
    received_at: float
    payload: bytes = b""


@dataclass(frozen=True)
class Raw:
    key: str
    payload: bytes
    received_at: float


class Subscription:
    """A zenoh subscriber feeding an :class:`Inbox` drained by one worker thread.

    Malformed payloads are logged (rate-limited), counted in ``stats.malformed`` and skipped;
    an exception in the handler is logged and counted in ``stats.failed``; neither stops the
    stream. Use as a context manager or call :meth:`close`.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        handler: Callable[[Received], None],
        message_type: type[Message] | None = None,
        *,
        capacity: int = 4096,
        on_malformed: Callable[[Raw, DecodeError], None] | None = None,
        name: str | None = None,
    ) -> None:
        self.key_expr = key_expr
        self._handler = handler
        self._type = message_type
        self._on_malformed = on_malformed
        self._inbox: Inbox[Raw] = Inbox(capacity, Overflow.DROP_OLDEST)
        self._last_warning = 0.0
        self._worker = threading.Thread(
            target=self._run, name=name or f"sub:{key_expr}", daemon=True
        )
        self._worker.start()
        self._subscriber = session.declare_subscriber(key_expr, self._on_sample)

    @property
    def stats(self) -> InboxStats:
        return self._inbox.stats

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # Runs on a zenoh thread: copy out and return at once.
        self._inbox.push(Raw(str(sample.key_expr), sample.payload.to_bytes(), time.time()))

    def _run(self) -> None:
        while True:
            raw = self._inbox.pop()
            if raw is None:
                if self._inbox.closed:
                    return
                continue
            self._process(raw)

    def _process(self, raw: Raw) -> None:
        try:
            message = decode(raw.payload, self._type)
        except DecodeError as exc:
            self.stats.malformed += 1
            self._warn_malformed(raw, exc)
            if self._on_malformed is not None:
                self._on_malformed(raw, exc)
            return
        try:
            self._handler(Received(raw.key, message, raw.received_at, raw.payload))
        except Exception:
            self.stats.failed += 1
            log.exception("handler for %s failed on a %s", raw.key, message.TYPE)
            return
        self.stats.delivered += 1

    def _warn_malformed(self, raw: Raw, exc: DecodeError) -> None:
        now = time.monotonic()
        if now - self._last_warning > 1.0:
            self._last_warning = now
            log.warning(
                "skipping malformed message on %s (%d so far): %s",
                raw.key,
                self.stats.malformed,
                exc,
            )

    def close(self, timeout: float = 1.0) -> None:
        """Undeclare the subscriber, let the worker drain what is queued (up to ``timeout`` s),
        and stop it."""
        self._subscriber.undeclare()
        self._inbox.close()
        self._worker.join(timeout)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
