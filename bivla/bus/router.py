"""An embedded Zenoh router: a session in ``mode: router``, for machines without ``zenohd``."""

from __future__ import annotations

import threading

from bivla.bus.config import DEFAULT_ROUTER_ENDPOINT, BusSettings
from bivla.bus.session import open_session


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
