"""Clean shutdown on SIGINT/SIGTERM, shared by every service's main: the stop event, start-up
work that a signal can cut short, and a teardown that stays within the 2 s exit budget."""

from __future__ import annotations

import contextlib
import gc
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import TypeVar

T = TypeVar("T")
START_POLL_S = 0.05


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


def unless_stopped(
    stop: threading.Event, work: Callable[[], T], name: str = "start-up"
) -> T | None:
    """``work()``'s result, or ``None`` within :data:`START_POLL_S` s of ``stop`` being set.

    For start-up work that takes seconds in native code (loading a model, exporting it), where
    the main thread would only see a signal once the call returned: the work runs on a daemon
    thread while the main thread waits. A stopped work is left running; it dies with the
    process, so it must not hold anything that needs closing (a session, a half-renamed file).

    Raises:
        Whatever ``work`` raised (re-raised in the caller's thread).
    """
    done = threading.Event()
    outcome: list[T] = []
    failure: list[BaseException] = []

    def run() -> None:
        try:
            outcome.append(work())
        except BaseException as exc:  # relayed to the caller, whatever it is
            failure.append(exc)
        finally:
            done.set()

    threading.Thread(target=run, name=name, daemon=True).start()
    while not done.wait(START_POLL_S):
        if stop.is_set():
            return None
    if failure:
        raise failure[0]
    return outcome[0]


def skip_final_collection() -> None:
    """Freeze the heap once all work is done: with torch loaded, the garbage collections of
    interpreter teardown took 1-3 s on a busy 2-core machine (0.4 s frozen), which broke the
    2 s exit budget. Finalisers and atexit handlers still run."""
    gc.freeze()
