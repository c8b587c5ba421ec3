"""Typed settings of the gateway (environment prefix ``BIVLA_GATEWAY_``), read once at start."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from bivla import keys


class GatewaySettings(BaseSettings):
    """How the gateway serves HTTP and talks to the robot.

    Attributes:
        host: address to bind; ``127.0.0.1`` by default (the compose file sets ``0.0.0.0``).
        port: TCP port.
        token: bearer token required by mutating endpoints; ``None``: no auth (local only).
        cors_origins: allowed CORS origins, comma-separated in env; empty: CORS off. Without
            a token they are also the only other origins that may post (see
            :mod:`services.gateway.guard`).
        allowed_hosts: without a token, ``Host`` names accepted besides the loopback names and
            ``host`` (comma-separated in env; e.g. a LAN name when bound to 0.0.0.0).
        robots: robot ids this gateway operates (the first is the default), comma-separated.
        body_limit: largest accepted request body, bytes.
        control_timeout_s: wait for a robot control reply, s (reset loads a scene: seconds).
        language_timeout_s: wait for an embedding from the language service, s.
        status_timeout_s: wait for the robot's status in ``GET /status``, s.
        status_max_age_s: ``GET /status`` reuses a robot status this young (0: always ask);
            any robot event or control reply replaces it.
        sse_queue: events buffered per SSE client before the oldest are dropped.
        sse_ping_s: keep-alive comment period on idle SSE streams, s.
        joints_hz: rate of the downsampled joint stream offered on ``/events?joints=true``.
        mjpeg_fps: most frames per second sent on an MJPEG stream.
        stall_s: a heartbeat older than this, or reporting more stall, marks a service stalled.
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_GATEWAY_", extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(8080, ge=0, le=65535)
    token: SecretStr | None = None
    cors_origins: Annotated[list[str], NoDecode] = []
    allowed_hosts: Annotated[list[str], NoDecode] = []
    robots: Annotated[list[str], NoDecode] = [keys.DEFAULT_ROBOT]
    body_limit: int = Field(16 * 1024, ge=256, le=16 * 1024 * 1024)
    control_timeout_s: float = Field(15.0, gt=0, le=120)
    language_timeout_s: float = Field(5.0, gt=0, le=120)
    status_timeout_s: float = Field(1.0, gt=0, le=30)
    status_max_age_s: float = Field(0.1, ge=0, le=10)
    sse_queue: int = Field(256, ge=1, le=100_000)
    sse_ping_s: float = Field(15.0, gt=0, le=300)
    joints_hz: float = Field(20.0, gt=0, le=200)
    mjpeg_fps: float = Field(15.0, gt=0, le=100)
    stall_s: float = Field(3.0, gt=0)

    @field_validator("cors_origins", "allowed_hosts", "robots", mode="before")
    @classmethod
    def _split(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value

    @field_validator("robots")
    @classmethod
    def _robots(cls, value: list[str]) -> list[str]:
        if not value:
            raise ValueError("at least one robot id is needed")
        return [keys.segment(robot, "robot") for robot in value]

    @field_validator("token")
    @classmethod
    def _token(cls, value: SecretStr | None) -> SecretStr | None:
        if value is not None and not value.get_secret_value():
            return None  # an empty env var means "no token", not "the empty token"
        return value

    @property
    def default_robot(self) -> str:
        return self.robots[0]
