"""``POST /instructions``: give the robot an instruction (embedded by the language service)."""

from __future__ import annotations

from functools import partial

from anyio import to_thread
from fastapi import APIRouter, Depends

from services.gateway.auth import require_token
from services.gateway.deps import ContextDep
from services.gateway.models import InstructionIn, InstructionOut
from services.gateway.operations import give_instruction
from services.gateway.responses import ERRORS

router = APIRouter(tags=["instructions"], dependencies=[Depends(require_token)])


@router.post(
    "/instructions",
    response_model=InstructionOut,
    responses=ERRORS,
    summary="Set the robot's instruction",
)
async def post_instruction(body: InstructionIn, context: ContextDep) -> InstructionOut:
    """Embed the text with the language service, set it on the robot, and publish it on
    ``bivla/operator/instruction``. 503 naming the service that did not answer; then nothing
    is published and the robot is untouched."""
    robot = context.robot(body.robot)
    return await to_thread.run_sync(partial(give_instruction, context, robot, body.text))
