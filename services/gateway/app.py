"""The FastAPI application: routers, error replies, middleware, and a lifespan that holds the
gateway's one Zenoh session (bridge + presence) while the app serves."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline

from bivla import __version__
from bivla.bus import BusSettings, Presence, open_session
from services.gateway.deps import Context
from services.gateway.errors import GatewayError
from services.gateway.guard import RequestGuard, RequestRules
from services.gateway.limits import BodyLimit
from services.gateway.responses import AsciiJSONResponse, validation_error
from services.gateway.routers import (
    cameras,
    episodes,
    events,
    health,
    instructions,
    page,
    safety,
    status,
)
from services.gateway.routers.page import STATIC
from services.gateway.settings import GatewaySettings
from services.gateway.state import EventHub

DESCRIPTION = (
    "Operator API of the Bi-VLA workcell. Mutating endpoints need `Authorization: Bearer "
    "<token>` when `BIVLA_GATEWAY_TOKEN` is set; reads are open. Without a token, requests "
    "must name an allowed Host and mutations from another web page's origin are refused (403). "
    "Mutation bodies must be `application/json` (415)."
)


def _emitter(hub: EventHub, loop: asyncio.AbstractEventLoop):
    def emit(event: str, data: dict[str, Any]) -> None:
        with contextlib.suppress(RuntimeError):  # the loop closed during shutdown
            loop.call_soon_threadsafe(hub.publish, event, data)

    return emit


async def _beat(presence: Presence, period: float = 0.25) -> None:
    """The gateway's heartbeat progress: the event loop is alive and turning."""
    while True:
        presence.beat()
        await asyncio.sleep(period)


def _lifespan(context: Context, bus: BusSettings):
    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from services.gateway.zenoh_bridge import ZenohBridge

        context.hub = EventHub(context.settings.sse_queue)
        emit = _emitter(context.hub, asyncio.get_running_loop())
        with open_session(bus) as session:
            context.bridge = ZenohBridge(
                session,
                context.settings,
                context.frames,
                context.services,
                context.statuses,
                emit,
            )
            try:
                with Presence(session, "gateway") as presence:
                    beating = asyncio.create_task(_beat(presence))
                    yield
                    beating.cancel()
            finally:
                context.bridge.close()
                context.bridge = None

    return lifespan


async def _gateway_error(request: Request, exc: Exception) -> AsciiJSONResponse:
    if not isinstance(exc, GatewayError):
        raise exc
    return AsciiJSONResponse(exc.body(), status_code=exc.status)


def create_app(settings: GatewaySettings, bus: BusSettings) -> FastAPI:
    """The gateway app; its lifespan opens a session with ``bus`` and closes it at shutdown."""
    context = Context(settings)
    # The API docs (/docs, /redoc) from assets packaged with fastapi-offline: FastAPI's own
    # pages load them from a CDN, and were blank on an offline machine.
    app = FastAPIOffline(
        title="bivla gateway",
        version=__version__,
        description=DESCRIPTION,
        lifespan=_lifespan(context, bus),
        default_response_class=AsciiJSONResponse,
    )
    app.state.context = context
    app.add_exception_handler(GatewayError, _gateway_error)
    app.add_exception_handler(RequestValidationError, validation_error)
    for module in (instructions, episodes, safety, status, events, cameras, health, page):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    app.add_middleware(BodyLimit, limit=settings.body_limit)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(RequestGuard, rules=RequestRules.of(settings))  # outermost: first
    return app
