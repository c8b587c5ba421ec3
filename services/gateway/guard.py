"""ASGI middleware that keeps other web pages from driving the robot through a gateway.

Without ``BIVLA_GATEWAY_TOKEN`` any page a browser shows could post to the gateway on
loopback: a cross-origin ``text/plain`` POST is a "simple" request (no CORS preflight), and a
page on a name the attacker re-points at 127.0.0.1 (DNS rebinding) is even same-origin. So,
without a token:

* a request whose ``Host`` is not an allowed host is refused (400): the loopback names, the
  bind address and ``BIVLA_GATEWAY_ALLOWED_HOSTS``;
* a mutation (any method but GET, HEAD, OPTIONS) whose ``Origin`` -- or, without one, whose
  ``Referer`` -- is not the gateway's own (its ``Host``) or a configured CORS origin is refused
  (403). A client that sends neither (curl, httpx, the CLI) is not a web page and passes.

With a token those checks are off (a page cannot know the token). Always: a mutation whose
body is not ``application/json`` is refused (415); a bodiless one needs no content type.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from urllib.parse import urlsplit

from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from services.gateway.settings import GatewaySettings

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})
_ANY_ADDRESS = frozenset({"", "0.0.0.0", "::"})


@dataclass(frozen=True)
class RequestRules:
    """What the guard allows, read once from the settings.

    Attributes:
        hosts: allowed ``Host`` names (lower case, no port); ``None``: any (a token is set).
        check_origin: refuse mutations from another origin (no token is set).
        trusted_origins: origins allowed to mutate besides the gateway's own (CORS origins).
    """

    hosts: frozenset[str] | None
    check_origin: bool
    trusted_origins: frozenset[str]

    @classmethod
    def of(cls, settings: GatewaySettings) -> RequestRules:
        trusted = frozenset(origin.rstrip("/").lower() for origin in settings.cors_origins)
        if settings.token is not None:
            return cls(None, False, trusted)
        hosts = set(LOOPBACK_HOSTS) | {host.lower() for host in settings.allowed_hosts}
        if settings.host not in _ANY_ADDRESS:
            hosts.add(settings.host.strip("[]").lower())
        return cls(frozenset(hosts), True, trusted)

    def refusal(self, method: str, headers: Mapping[str, str]) -> tuple[int, str] | None:
        """``(status, reason)`` to refuse a request with these (lower-case) headers, or
        ``None`` to let it through."""
        host = headers.get("host", "")
        if self.hosts is not None and host_name(host) not in self.hosts:
            allowed = ", ".join(sorted(self.hosts))
            return 400, (
                f"Host {host!r} is not allowed (allowed: {allowed}; add names with "
                "BIVLA_GATEWAY_ALLOWED_HOSTS)"
            )
        if method in SAFE_METHODS:
            return None
        if self.check_origin:
            problem = self._origin_problem(headers, host)
            if problem is not None:
                return 403, problem
        problem = content_type_problem(headers)
        return None if problem is None else (415, problem)

    def _origin_problem(self, headers: Mapping[str, str], host: str) -> str | None:
        source = headers.get("origin") or headers.get("referer")
        if source is None:
            return None  # not a browser page
        origin = origin_of(source)
        if origin is not None and (
            origin in self.trusted_origins or urlsplit(origin).netloc == host.lower()
        ):
            return None
        return (
            f"cross-origin request refused: {source!r} is not this gateway's page "
            f"(http://{host}); set BIVLA_GATEWAY_TOKEN or BIVLA_GATEWAY_CORS_ORIGINS to allow it"
        )


def host_name(host: str) -> str:
    """The name in a ``Host`` header, lower case, without the port (``[::1]:80`` -> ``::1``)."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def origin_of(url: str) -> str | None:
    """``scheme://host[:port]`` of an http(s) URL (an ``Origin`` or a ``Referer``), lower
    case; ``None`` for anything else (``null``, ``file:``, garbage)."""
    try:
        parts = urlsplit(url.strip())
    except ValueError:
        return None
    if parts.scheme.lower() not in ("http", "https") or not parts.netloc:
        return None
    return f"{parts.scheme}://{parts.netloc}".lower()


def content_type_problem(headers: Mapping[str, str]) -> str | None:
    """Why a mutation's body type is refused (``None``: JSON, or no body and no type)."""
    content_type = headers.get("content-type")
    if content_type is None:
        has_body = "transfer-encoding" in headers or headers.get("content-length", "0") != "0"
        return "a request body needs Content-Type: application/json" if has_body else None
    media = content_type.split(";", 1)[0].strip().lower()
    kind, _, subtype = media.partition("/")
    if kind == "application" and (subtype == "json" or subtype.endswith("+json")):
        return None
    return f"Content-Type {media!r} is not accepted: send application/json"


class RequestGuard:
    """Refuse HTTP requests that :meth:`RequestRules.refusal` refuses, before the app runs."""

    def __init__(self, app: ASGIApp, rules: RequestRules) -> None:
        self.app = app
        self.rules = rules

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            headers = {
                name.decode("latin-1"): value.decode("latin-1")
                for name, value in scope.get("headers", ())
            }
            problem = self.rules.refusal(scope["method"], headers)
            if problem is not None:
                await JSONResponse({"detail": problem[1]}, problem[0])(scope, receive, send)
                return
        await self.app(scope, receive, send)
