"""Commands from other threads, executed on the loop thread between two ticks.

Control requests arrive on Zenoh worker threads but the simulator and the controller belong to
the 1 kHz loop thread. A request is queued with a future; the loop drains the queue at the start
of a tick and completes the futures. Pure logic: no zenoh here.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

from bivla.errors import RequestError
from bivla.messages import ControlAction, ControlRequest


@dataclass(frozen=True)
class Command:
    action: ControlAction
    request: ControlRequest
    future: Future


class CommandQueue:
    """A thread-safe queue of commands whose results come back through futures."""

    def __init__(self) -> None:
        self._pending: collections.deque[Command] = collections.deque()
        self._lock = threading.Lock()
        self._refusal: str | None = None

    def submit(self, action: ControlAction, request: ControlRequest) -> Future:
        """Queue a command; the future gets what the loop's executor returned or raised (a
        :class:`RequestError` with code ``unavailable`` once the queue is closed)."""
        future: Future = Future()
        with self._lock:
            if self._refusal is None:
                self._pending.append(Command(action, request, future))
                return future
        future.set_exception(RequestError(self._refusal, code="unavailable"))
        return future

    def close(self, reason: str) -> None:
        """The loop drains no more: refuse the queued commands and every later one with
        ``reason`` at once (their requesters would otherwise wait out their timeout)."""
        with self._lock:
            self._refusal = reason
            batch = list(self._pending)
            self._pending.clear()
        for command in batch:
            if command.future.set_running_or_notify_cancel():
                command.future.set_exception(RequestError(reason, code="unavailable"))

    def drain(self, execute: Callable[[ControlAction, ControlRequest], Any]) -> int:
        """Run every queued command through ``execute`` (on the calling thread); returns how
        many ran. Exceptions are delivered to the command's future, never raised here."""
        with self._lock:
            batch = list(self._pending)
            self._pending.clear()
        for command in batch:
            if not command.future.set_running_or_notify_cancel():
                continue
            try:
                command.future.set_result(execute(command.action, command.request))
            except Exception as exc:  # delivered to the waiting requester
                command.future.set_exception(exc)
        return len(batch)

    def __len__(self) -> int:
        return len(self._pending)
