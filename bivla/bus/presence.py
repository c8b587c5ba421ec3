"""A service's presence on the network: liveliness token + progress heartbeat."""

from __future__ import annotations

import os
import threading
import time
import uuid

import zenoh

from bivla import keys
from bivla.codec import encode
from bivla.messages import Heartbeat


class Presence:
    """Declares ``bivla/alive/{service}/{instance}`` and publishes a :class:`Heartbeat`.

    Declare it only once the service is ready to serve (after warm-up), so that a token that is
    up means "usable". Call :meth:`beat` from the service's main loop: the heartbeat's
    ``stalled_s`` then shows how long the loop has not progressed, which reveals a hung process
    long before its liveliness lease (10 s) runs out.

    Args:
        session: an open session.
        service: service name, e.g. ``robot``.
        instance: a per-process id (``None``: a random one); the robot uses its robot id.
        period: heartbeat period, s.
    """

    def __init__(
        self,
        session: zenoh.Session,
        service: str,
        instance: str | None = None,
        period: float = 0.5,
    ) -> None:
        self.service = service
        self.instance = instance or uuid.uuid4().hex[:8]
        self.state = "ready"
        self._period = period
        self._last_progress = time.monotonic()
        self._stop = threading.Event()
        # Always keyed by instance, so replicas of one service never share a token.
        self._token = session.liveliness().declare_token(keys.alive(service, self.instance))
        self._publisher = session.declare_publisher(keys.heartbeat(service, self.instance))
        self._thread = threading.Thread(target=self._run, name=f"heartbeat:{service}", daemon=True)
        self._thread.start()

    def beat(self, state: str | None = None) -> None:
        """Report progress of the main loop (and optionally a new short state)."""
        self._last_progress = time.monotonic()
        if state is not None:
            self.state = state

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0 if seq == 0 else self._period):
            beat = Heartbeat(
                service=self.service,
                instance=self.instance,
                pid=os.getpid(),
                seq=seq,
                wall_time=time.time(),
                stalled_s=time.monotonic() - self._last_progress,
                state=self.state,
            )
            try:
                self._publisher.put(encode(beat))
            except zenoh.ZError:
                return  # the session was closed under us: nothing left to report to
            seq += 1

    def close(self) -> None:
        """Stop the heartbeat and undeclare the token (others see the service go down)."""
        self._stop.set()
        self._thread.join(2 * self._period + 1.0)
        self._publisher.undeclare()
        self._token.undeclare()

    def __enter__(self) -> Presence:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def live_tokens(session: zenoh.Session, timeout: float = 2.0) -> list[str]:
    """Keys of every liveliness token under ``bivla/alive/**``, sorted."""
    replies = session.liveliness().get(keys.ALIVE_ALL, timeout=timeout)
    return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)


def live_services(session: zenoh.Session, timeout: float = 1.0) -> set[str]:
    """Names of the services that hold at least one token."""
    return {keys.service_of_alive_key(token) or token for token in live_tokens(session, timeout)}
