"""Typed Zenoh settings and the ``zenoh.Config`` built from them."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated, Literal

from pydantic import SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


class BusSettings(BaseSettings):
    """How a process joins the Zenoh network (environment prefix ``BIVLA_ZENOH_``).

    Attributes:
        mode: ``client`` (talk through a router: the default, and what docker compose uses),
            ``peer`` or ``router``.
        connect: endpoints to connect to, e.g. ``tcp/127.0.0.1:7447``; comma-separated in env.
        listen: endpoints to listen on (routers and peers).
        multicast_scouting: discover peers by UDP multicast. Off by default: it does not cross
            Docker networks and surprises people on shared LANs.
        connect_timeout_ms: how long opening a session waits for its ``connect`` endpoints, ms
            (-1: forever). Lets a service start before its router.
        user, password: this session's credentials (Zenoh user/password authentication), for a
            router started with a users file; both or neither. Unset on loopback development.
        users_file: routers (and peers) only: a file of ``user:password`` lines; with it every
            session that joins must authenticate as one of them (others cannot connect, so
            they reach no key, ``bivla/{robot}/control/*`` included).
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_ZENOH_", extra="forbid")

    mode: Literal["client", "peer", "router"] = "client"
    connect: Annotated[list[str], NoDecode] = [DEFAULT_ROUTER_ENDPOINT]
    listen: Annotated[list[str], NoDecode] = []
    multicast_scouting: bool = False
    connect_timeout_ms: int = 5000
    user: str | None = None
    password: SecretStr | None = None
    users_file: Path | None = None

    @field_validator("connect", "listen", mode="before")
    @classmethod
    def _split(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, value: list[str]) -> list[str]:
        for endpoint in value:
            if not _ENDPOINT.match(endpoint):
                raise ValueError(f"{endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        return value

    @field_validator("connect_timeout_ms")
    @classmethod
    def _timeout(cls, value: int) -> int:
        if value < -1:
            raise ValueError("must be -1 (wait forever) or >= 0 ms")
        return value

    @model_validator(mode="after")
    def _credentials(self) -> BusSettings:
        if (self.user is None) != (self.password is None):
            raise ValueError(
                "set both BIVLA_ZENOH_USER and BIVLA_ZENOH_PASSWORD (the session's credentials "
                "for an authenticating router), or neither"
            )
        if self.users_file is not None and not self.users_file.is_file():
            raise ValueError(f"users_file {self.users_file} is not a file of user:password lines")
        return self

    def config_entries(self) -> dict[str, object]:
        """The Zenoh configuration keys this sets, as plain data (what :func:`zenoh_config`
        inserts; unit-testable without zenoh). Holds the password in clear: never log it."""
        entries: dict[str, object] = {
            "mode": self.mode,
            "connect/endpoints": self.connect,
            "scouting/multicast/enabled": self.multicast_scouting,
            "connect/timeout_ms": self.connect_timeout_ms,
        }
        if self.listen or self.mode != "client":
            entries["listen/endpoints"] = self.listen
        if self.user is not None and self.password is not None:
            entries["transport/auth/usrpwd/user"] = self.user
            entries["transport/auth/usrpwd/password"] = self.password.get_secret_value()
        if self.users_file is not None and self.mode != "client":
            entries["transport/auth/usrpwd/dictionary_file"] = str(self.users_file)
        return entries


def zenoh_config(settings: BusSettings):  # -> zenoh.Config
    """Build the ``zenoh.Config`` for ``settings``."""
    import zenoh

    config = zenoh.Config()
    for key, value in settings.config_entries().items():
        config.insert_json5(key, json.dumps(value))
    return config
