"""An embedded Zenoh router: a session in ``mode: router``, for machines without ``zenohd``."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from bivla.bus.config import DEFAULT_ROUTER_ENDPOINT, BusSettings
from bivla.bus.session import open_session
from bivla.errors import BusError


def router_settings(listen: list[str] | None = None) -> BusSettings:
    """Router settings listening on ``listen`` (default ``tcp/127.0.0.1:7447``), multicast off."""
    return BusSettings(
        mode="router",
        listen=listen or [DEFAULT_ROUTER_ENDPOINT],
        connect=[],
        multicast_scouting=False,
        connect_timeout_ms=0,
    )


def run_router(
    stop: threading.Event, listen: list[str] | None = None, ready: threading.Event | None = None
) -> None:
    """Route until ``stop`` is set. ``ready`` is set once the router listens."""
    with open_session(router_settings(listen)):
        if ready is not None:
            ready.set()
        stop.wait()


@contextlib.contextmanager
def embedded_router(listen: list[str], timeout: float = 10.0) -> Iterator[list[str]]:
    """Run a router on a thread of this process while the ``with`` block runs (tests, benches).

    Raises:
        BusError: it did not start listening within ``timeout`` s.
    """
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=run_router, args=(stop, listen, ready), daemon=True)
    thread.start()
    if not ready.wait(timeout):
        raise BusError(f"embedded router did not start on {', '.join(listen)}")
    try:
        yield listen
    finally:
        stop.set()
        thread.join(5)
