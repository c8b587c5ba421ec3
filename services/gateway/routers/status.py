"""``GET /status``: services alive, the robot's state, the last event."""

from __future__ import annotations

from functools import partial
from typing import Annotated

from anyio import to_thread
from fastapi import APIRouter, Query

from services.gateway.deps import ContextDep
from services.gateway.errors import GatewayError
from services.gateway.models import ServiceOut, StatusOut
from services.gateway.operations import current_status
from services.gateway.responses import UNPROCESSABLE

router = APIRouter(tags=["status"])


@router.get("/status", response_model=StatusOut, responses=UNPROCESSABLE, summary="System status")
async def get_status(
    context: ContextDep,
    robot: Annotated[str | None, Query(max_length=64, description="robot id")] = None,
) -> StatusOut:
    """Which services are alive (liveliness tokens) or stalled (heartbeats), and the robot's
    mode, task, phase, instruction and last outcome. ``robot`` is null (with ``robot_error``)
    when the robot does not answer; this endpoint itself never needs the robot."""
    name = context.robot(robot)
    robot_status, robot_error = None, None
    try:
        robot_status = await to_thread.run_sync(partial(current_status, context, name))
    except GatewayError as exc:
        robot_error = exc.detail
    services = context.services.snapshot(context.settings.stall_s)
    hub = context.hub
    recent = hub.recent[-1].data if hub is not None and hub.recent else None
    return StatusOut(
        robot=robot_status,
        robot_error=robot_error,
        services={k: ServiceOut(**v) for k, v in services.items()},
        policy_model=robot_status.policy_model if robot_status is not None else None,
        last_event=recent,
    )
