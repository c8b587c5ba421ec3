"""The gateway's errors and the HTTP status each one maps to."""

from __future__ import annotations

from bivla.errors import BivlaError


class GatewayError(BivlaError):
    """Base of the errors an endpoint turns into an HTTP reply (``status`` and ``detail``)."""

    status = 500

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail

    def body(self) -> dict[str, str]:
        return {"detail": self.detail}


class ServiceUnavailable(GatewayError):
    """A service needed for the request did not answer (503, naming the service)."""

    status = 503

    def __init__(self, service: str, detail: str) -> None:
        super().__init__(f"{service} service not reachable: {detail}")
        self.service = service

    def body(self) -> dict[str, str]:
        return {"detail": self.detail, "service": self.service}


class Refused(GatewayError):
    """The robot refused a control request: 409 (busy, fault, wrong state) or 422 (value)."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(detail)
        self.status = status


class BadRemoteReply(GatewayError):
    """A service answered with something unusable (502)."""

    status = 502


_CONFLICT_WORDS = (
    "is running",
    "already running",
    "in fault",
    "not in fault",
    "no episode",
    "already ran an episode",
    "busy",
)


_CONFLICT_CODES = frozenset({"busy", "conflict", "fault"})


def refusal(error: str | None, code: str | None = None) -> Refused:
    """Classify a robot refusal: a state conflict (``busy``, ``conflict``, ``fault``) is 409,
    a bad value 422. Replies without a code (older robots) are classified by their wording."""
    text = error or "refused without a reason"
    if code is not None:
        return Refused(409 if code in _CONFLICT_CODES else 422, text)
    status = 409 if any(word in text for word in _CONFLICT_WORDS) else 422
    return Refused(status, text)
