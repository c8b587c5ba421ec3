"""Wiring of the gateway: settings -> app (its lifespan holds the Zenoh session) -> uvicorn.

Exits within about 1.5 s of SIGINT/SIGTERM: open SSE and MJPEG streams get
:data:`GRACEFUL_S` to finish, then the lifespan closes the bridge, presence and session.
"""

from __future__ import annotations

import logging
import threading
from types import FrameType

from bivla.bus import BusSettings
from bivla.lifecycle import shutdown_on_signals
from services.gateway.app import create_app
from services.gateway.settings import GatewaySettings

log = logging.getLogger("bivla.gateway")
GRACEFUL_S = 0.5


def _server_class():
    import uvicorn

    class Server(uvicorn.Server):
        """Tells open streams to end as soon as a shutdown signal arrives."""

        def __init__(self, config: uvicorn.Config, stopping: threading.Event) -> None:
            super().__init__(config)
            self._stopping = stopping

        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            self._stopping.set()
            super().handle_exit(sig, frame)

    return Server


def serve(settings: GatewaySettings, bus: BusSettings) -> int:
    """Serve HTTP on ``settings.host:settings.port`` until SIGINT/SIGTERM; returns 0."""
    import uvicorn

    app = create_app(settings, bus)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level="warning",
        access_log=False,
        timeout_graceful_shutdown=GRACEFUL_S,
        lifespan="on",
    )
    server = _server_class()(config, app.state.context.stopping)
    if settings.token is None and settings.host not in ("127.0.0.1", "localhost", "::1"):
        log.warning("serving on %s without a token: anyone can move the robot", settings.host)
    # Our handlers are the ones uvicorn restores and re-raises to: they only set an event.
    with shutdown_on_signals():
        server.run()
    return 0 if server.started else 1
