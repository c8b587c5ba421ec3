"""Opening and closing Zenoh sessions safely."""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Iterator

import zenoh

from bivla.bus.config import BusSettings, zenoh_config
from bivla.errors import BusError

log = logging.getLogger(__name__)
_log_lock = threading.Lock()
_log_ready = False


def init_zenoh_logging(default: str = "error") -> None:
    """Route Zenoh's own logs through ``RUST_LOG`` (default ``error``); idempotent."""
    global _log_ready
    with _log_lock:
        if not _log_ready:
            zenoh.init_log_from_env_or(default)
            _log_ready = True


@contextlib.contextmanager
def open_session(settings: BusSettings | None = None) -> Iterator[zenoh.Session]:
    """Open a session for ``settings`` and always close it.

    Open sessions only after any ``fork`` (DESIGN section 7). An unclosed session keeps the
    process from exiting, hence the context manager.

    Raises:
        BusError: the session could not be opened (no router at the connect endpoints within
            the timeout, a listen port in use, ...).
    """
    settings = settings or BusSettings()
    init_zenoh_logging()
    try:
        session = zenoh.open(zenoh_config(settings))
    except zenoh.ZError as exc:
        raise BusError(
            f"cannot open a Zenoh {settings.mode} session{_hint(settings, str(exc))}: {exc}"
        ) from None
    try:
        yield session
    finally:
        session.close()


def _hint(settings: BusSettings, error: str) -> str:
    """What the user can do about a session that did not open."""
    if "Address already in use" in error:
        listen = ", ".join(settings.listen)
        return (
            f" ({listen or 'the port'} is taken: is another router, `bivla up` or `bivla run` "
            "using it? stop it or pick another port: `--port` of bivla up/run, `--listen` of "
            "bivla router)"
        )
    if settings.mode == "client":
        return (
            f" (no router at {', '.join(settings.connect)} within "
            f"{settings.connect_timeout_ms} ms? start one with `bivla router`)"
        )
    return ""
