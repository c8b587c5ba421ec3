"""Helpers of the fault-injection tests: a lockstep robot process with short hold limits, its
events as they come, and control requests."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from processes import ServiceProcess, client_env

from bivla import keys
from bivla.bus import Subscription, request
from bivla.messages import ControlReply, ControlRequest, Event, EventKind

HOLD_TIMEOUT_S = 0.5
"""Sim seconds a held autonomous episode waits before it ends (fault, with the cause)."""
ROBOT_ENV = {
    "BIVLA_ROBOT_HOLD_TIMEOUT_S": str(HOLD_TIMEOUT_S),
    "BIVLA_ROBOT_POLICY_TIMEOUT_S": "0.3",  # wall s a lockstep robot waits for a chunk
}


def lockstep_robot(endpoint: str, log_path: Path) -> ServiceProcess:
    """``python -m services.controller --clock lockstep`` with the short limits above."""
    return ServiceProcess(
        "services.controller",
        ["--clock", "lockstep"],
        client_env(endpoint, **ROBOT_ENV),
        log_path,
    )


def control(session, action: str, timeout: float = 15.0, **fields) -> ControlReply:
    return request(session, keys.control(action), ControlRequest(**fields), ControlReply, timeout)


class Events:
    """The robot's events from now on (``with Events(session) as events``)."""

    def __init__(self, session) -> None:
        self.seen: list[Event] = []
        self._changed = threading.Condition()
        self._sub = Subscription(session, keys.events(), self._add, Event)
        time.sleep(0.3)  # the subscription reaches the router

    def _add(self, received) -> None:
        with self._changed:
            self.seen.append(received.message)
            self._changed.notify_all()

    def first(
        self, kind: EventKind, timeout: float, after: int = 0, where=lambda event: True
    ) -> Event:
        """The first event of ``kind`` (and ``where(event)``) from index ``after`` on.

        Raises:
            AssertionError: none within ``timeout`` s (the events seen are listed).
        """
        with self._changed:
            found = self._changed.wait_for(
                lambda: [e for e in self.seen[after:] if e.kind is kind and where(e)], timeout
            )
        if not found:
            story = [(e.kind.value, e.reason, e.outcome) for e in self.seen[after:]]
            raise AssertionError(f"no {kind.value} event within {timeout} s: {story}")
        return found[0]

    def __enter__(self) -> Events:
        return self

    def __exit__(self, *exc: object) -> None:
        self._sub.close()


def autonomous_episode(session, events: Events, seed: int = 2) -> int:
    """Reset a Two-Target scene and start it autonomous; returns the index of the first event
    of the episode in ``events.seen``."""
    mark = len(events.seen)
    reply = control(session, "reset", task="two-target", condition="down", seed=seed)
    assert reply.ok, reply.error
    reply = control(session, "start", mode="autonomous")
    assert reply.ok, reply.error
    return mark


def status_ok(session) -> None:
    """The robot still answers: a status query comes back ok."""
    reply = control(session, "status", timeout=5)
    assert reply.ok and reply.status.robot == keys.DEFAULT_ROBOT, reply
