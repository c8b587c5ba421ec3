"""``GET /health``: liveness of the gateway itself, for orchestration."""

from __future__ import annotations

from fastapi import APIRouter

from services.gateway.deps import ContextDep
from services.gateway.models import HealthOut

router = APIRouter(tags=["health"])


@router.get("/health", response_model=HealthOut, summary="Gateway health")
async def health(context: ContextDep) -> HealthOut:
    """200 while the gateway serves; ``zenoh`` says whether it holds a Zenoh session;
    ``dropped_*`` count what the bus said that the gateway's bounded tables refused."""
    clients = context.hub.listeners if context.hub is not None else 0
    return HealthOut(
        status="ok",
        zenoh=context.bridge is not None,
        sse_clients=clients,
        dropped_presence=context.services.dropped,
        dropped_frames=context.frames.dropped,
    )
