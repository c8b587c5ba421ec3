"""An event as one log line and a severity, the same in Foxglove and in Rerun."""

from __future__ import annotations

import enum

from bivla.messages import Event, EventKind, Outcome


class Severity(enum.StrEnum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


def event_text(event: Event) -> str:
    """``kind`` then the event's set fields as ``name=value``, e.g.
    ``episode_ended outcome=dropped task=two-target``."""
    parts = [event.kind.value]
    for name in ("phase", "outcome", "mode"):
        value = getattr(event, name)
        if value is not None:
            parts.append(f"{name}={value.value}")
    if event.reason:
        parts.append(f"reason={event.reason!r}")
    parts.extend(f"{k}={v}" for k, v in event.detail.items())
    return " ".join(parts)


def severity(event: Event) -> Severity:
    """Faults are errors; a watchdog stop or an episode that did not succeed is a warning."""
    if event.kind is EventKind.FAULT:
        return Severity.ERROR
    failed = event.kind is EventKind.EPISODE_ENDED and event.outcome is not Outcome.SUCCESS
    if failed or event.kind is EventKind.WATCHDOG:
        return Severity.WARNING
    return Severity.INFO
