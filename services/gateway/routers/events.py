"""``GET /events``: Server-Sent Events of the robot's events (phases, episodes, modes, faults)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse

from services.gateway.deps import Context, ContextDep
from services.gateway.state import Listener, SseItem

router = APIRouter(tags=["events"])


def sse_frame(item: SseItem) -> str:
    """One event in the text/event-stream format."""
    data = json.dumps(item.data, separators=(",", ":"), allow_nan=False, default=str)
    return f"id: {item.id}\nevent: {item.event}\ndata: {data}\n\n"


async def _stream(
    request: Request, context: Context, listener: Listener, tick: float = 0.25
) -> AsyncIterator[str]:
    """Events as they come, a ping when idle; ends when the client or the server goes."""
    hub, idle = context.need_hub(), 0.0
    try:
        yield "retry: 2000\n: connected\n\n"
        while not context.stopping.is_set():
            try:
                item = await asyncio.wait_for(listener.queue.get(), tick)
            except TimeoutError:
                idle += tick
                if await request.is_disconnected():
                    return
                if idle >= context.settings.sse_ping_s:
                    idle = 0.0
                    yield ": ping\n\n"
                continue
            idle = 0.0
            yield sse_frame(item)
    finally:
        hub.leave(listener)


@router.get(
    "/events",
    summary="Live robot events (SSE)",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "event stream"}},
)
async def events(
    request: Request,
    context: ContextDep,
    joints: Annotated[bool, Query(description="also send leader/follower angles")] = False,
) -> StreamingResponse:
    """One SSE event per robot event, named by its kind (``phase``, ``episode_started``,
    ``episode_ended``, ``mode_changed``, ``fault``, ``instruction``, ...), the data a JSON
    object with ``gateway_time`` (Unix s when the gateway received it). A slow client loses
    its own oldest events, never anyone else's."""
    hub = context.need_hub()
    listener = hub.listen(joints=joints)
    return StreamingResponse(
        _stream(request, context, listener),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"},
    )
