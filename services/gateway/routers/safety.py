"""``POST /estop`` and ``POST /faults/clear``."""

from __future__ import annotations

from functools import partial
from typing import Annotated

from anyio import to_thread
from fastapi import APIRouter, Body, Depends

from bivla.messages import ControlAction
from services.gateway.auth import require_token
from services.gateway.deps import ContextDep
from services.gateway.models import ControlOut, RobotRef
from services.gateway.operations import robot_action
from services.gateway.responses import ERRORS

router = APIRouter(tags=["safety"], dependencies=[Depends(require_token)])


@router.post("/estop", response_model=ControlOut, responses=ERRORS, summary="Emergency stop")
async def estop(context: ContextDep, body: Annotated[RobotRef | None, Body()] = None) -> ControlOut:
    """Latch the robot in ``fault`` (ends a running episode); always accepted."""
    robot = context.robot(body.robot if body else None)
    return await to_thread.run_sync(partial(robot_action, context, robot, ControlAction.ESTOP))


@router.post("/faults/clear", response_model=ControlOut, responses=ERRORS, summary="Clear fault")
async def clear_fault(
    context: ContextDep, body: Annotated[RobotRef | None, Body()] = None
) -> ControlOut:
    """Leave ``fault`` for ``hold``; 409 when the robot is not in fault."""
    robot = context.robot(body.robot if body else None)
    action = ControlAction.CLEAR_FAULT
    return await to_thread.run_sync(partial(robot_action, context, robot, action))
