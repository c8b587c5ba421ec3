"""What endpoints depend on: the gateway's context (settings, bridge, stores) and the robot id."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, Request

from services.gateway.errors import Refused, ServiceUnavailable
from services.gateway.settings import GatewaySettings
from services.gateway.state import EventHub, FrameStore, ServiceTable, StatusCache
from services.gateway.zenoh_bridge import ZenohBridge

SERVICES = ("robot", "policy", "language", "recorder", "gateway")
"""Services shown in ``GET /status`` (the router has no token)."""


@dataclass
class Context:
    """One gateway's state; ``bridge`` is set while the lifespan holds a Zenoh session."""

    settings: GatewaySettings
    frames: FrameStore = field(default_factory=FrameStore)
    services: ServiceTable = field(default_factory=lambda: ServiceTable(SERVICES))
    statuses: StatusCache = field(init=False)
    hub: EventHub | None = None
    bridge: ZenohBridge | None = None
    stopping: threading.Event = field(default_factory=threading.Event)
    """Set when the server begins to shut down: open streams end."""

    def __post_init__(self) -> None:
        self.statuses = StatusCache(self.settings.status_max_age_s)

    def need_bridge(self) -> ZenohBridge:
        if self.bridge is None:
            raise ServiceUnavailable("zenoh", "the gateway has no Zenoh session")
        return self.bridge

    def need_hub(self) -> EventHub:
        if self.hub is None:
            raise ServiceUnavailable("gateway", "the event hub is not running")
        return self.hub

    def robot(self, robot: str | None) -> str:
        """``robot`` if this gateway operates it (the default robot for ``None``).

        Raises:
            Refused: 422 naming the robots this gateway operates.
        """
        if robot is None:
            return self.settings.default_robot
        if robot not in self.settings.robots:
            known = ", ".join(self.settings.robots)
            raise Refused(422, f"unknown robot {robot!r}; this gateway operates: {known}")
        return robot


def get_context(request: Request) -> Context:
    """The :class:`Context` of the app serving ``request``."""
    return request.app.state.context


ContextDep = Annotated[Context, Depends(get_context)]
"""Endpoint parameter type: the app's :class:`Context`."""
