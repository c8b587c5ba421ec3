"""``POST /episodes`` and ``POST /episodes/stop``."""

from __future__ import annotations

from functools import partial
from typing import Annotated

from anyio import to_thread
from fastapi import APIRouter, Body, Depends

from bivla.messages import ControlAction
from services.gateway.auth import require_token
from services.gateway.deps import ContextDep
from services.gateway.models import ControlOut, EpisodeIn, RobotRef
from services.gateway.operations import robot_action, start_episode
from services.gateway.responses import ERRORS

router = APIRouter(prefix="/episodes", tags=["episodes"], dependencies=[Depends(require_token)])


@router.post("", response_model=ControlOut, responses=ERRORS, summary="Start an episode")
async def post_episode(body: EpisodeIn, context: ContextDep) -> ControlOut:
    """Reset the scene (task, condition, seed), set the instruction if given, and start the
    episode in ``teleop`` (scripted operator) or ``autonomous`` (policy) mode. 409 when the
    robot is busy or in fault; 503 naming the service that is not reachable."""
    robot = context.robot(body.robot)
    return await to_thread.run_sync(partial(start_episode, context, robot, body))


@router.post("/stop", response_model=ControlOut, responses=ERRORS, summary="Stop the episode")
async def stop_episode(
    context: ContextDep, body: Annotated[RobotRef | None, Body()] = None
) -> ControlOut:
    """Stop the running episode (outcome ``stopped``); 409 when none is running."""
    robot = context.robot(body.robot if body else None)
    return await to_thread.run_sync(partial(robot_action, context, robot, ControlAction.STOP))
