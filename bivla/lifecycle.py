"""Clean shutdown on SIGINT/SIGTERM, shared by every service's main."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType


@contextlib.contextmanager
def shutdown_on_signals() -> Iterator[threading.Event]:
    """Yield an event that is set on SIGINT or SIGTERM; previous handlers are restored after.

    Services run their loop until the event is set, then leave their ``with`` blocks, which
    closes every Zenoh entity and the session (the design's 2 s exit budget).
    Only the main thread can install signal handlers; elsewhere the event is only set by hand.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handle(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
