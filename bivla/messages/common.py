"""Messages every service uses: error replies and heartbeats."""

from __future__ import annotations

from bivla.messages.base import Message, message


@message
class ErrorReply(Message):
    """Sent with ``reply_err`` by any queryable that refuses or fails a request.

    Attributes:
        code: short machine-readable reason, e.g. ``"bad_request"``, ``"busy"``, ``"internal"``.
        message: what was wrong, in words a user can act on.
    """

    TYPE = "error_reply"
    code: str
    message: str


@message
class Heartbeat(Message):
    """Published by every service on ``bivla/heartbeat/{service}`` (about 2 Hz).

    A liveliness token only disappears when a process dies or its lease (10 s) runs out; the
    heartbeat also reveals a process that is alive but stuck.

    Attributes:
        service: service name (``robot``, ``policy``, ...).
        instance: unique id of this process (several policy replicas may run).
        pid: operating-system process id.
        seq: heartbeat counter since start.
        wall_time: Unix time of sending, s.
        stalled_s: time since the service's main loop last reported progress, s.
        state: free-form short state (``"ready"``, ``"episode"``, ...).
    """

    TYPE = "heartbeat"
    service: str
    instance: str
    pid: int
    seq: int
    wall_time: float
    stalled_s: float = 0.0
    state: str = "ready"
