"""An embedded Zenoh router: a session in ``mode: router``, for machines without ``zenohd``."""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import threading
from collections.abc import Iterator
from pathlib import Path

from bivla.bus.config import DEFAULT_ROUTER_ENDPOINT, BusSettings
from bivla.bus.session import open_session
from bivla.errors import BusError, ConfigError

log = logging.getLogger(__name__)


def router_settings(listen: list[str] | None = None, users_file: Path | None = None) -> BusSettings:
    """Router settings listening on ``listen`` (default ``tcp/127.0.0.1:7447``), multicast off;
    with ``users_file`` (``user:password`` lines) every joining session must authenticate.

    Raises:
        ConfigError: ``users_file`` is not a file.
    """
    if users_file is not None and not Path(users_file).is_file():
        raise ConfigError(f"users file {users_file}: no such file (one user:password a line)")
    return BusSettings(
        mode="router",
        listen=listen or [DEFAULT_ROUTER_ENDPOINT],
        connect=[],
        multicast_scouting=False,
        connect_timeout_ms=0,
        users_file=users_file,
    )


def is_loopback(endpoint: str) -> bool:
    """Whether ``endpoint`` (``proto/host:port``) only accepts connections of this machine."""
    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: assume it is reachable from elsewhere


def warn_if_open(settings: BusSettings) -> None:
    """Log a warning when a router listens beyond loopback without authentication."""
    exposed = [e for e in settings.listen if not is_loopback(e)]
    if exposed and settings.users_file is None:
        log.warning(
            "the router listens on %s without authentication: any host that reaches it can "
            "move the robot; give it a users file (--users-file, BIVLA_ZENOH_USERS_FILE)",
            ", ".join(exposed),
        )


def run_router(
    stop: threading.Event,
    listen: list[str] | None = None,
    ready: threading.Event | None = None,
    users_file: Path | None = None,
) -> None:
    """Route until ``stop`` is set. ``ready`` is set once the router listens."""
    with open_session(router_settings(listen, users_file)):
        if ready is not None:
            ready.set()
        stop.wait()


@contextlib.contextmanager
def embedded_router(
    listen: list[str], timeout: float = 10.0, users_file: Path | None = None
) -> Iterator[list[str]]:
    """Run a router on a thread of this process while the ``with`` block runs (tests, benches);
    ``users_file``: see :func:`router_settings`.

    Raises:
        BusError: it did not start listening within ``timeout`` s.
    """
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(
        target=run_router, args=(stop, listen, ready, users_file), daemon=True
    )
    thread.start()
    if not ready.wait(timeout):
        raise BusError(f"embedded router did not start on {', '.join(listen)}")
    try:
        yield listen
    finally:
        stop.set()
        thread.join(5)
