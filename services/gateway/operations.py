"""The multi-step operator actions, each checked in full before its first side effect.

Blocking (Zenoh requests): endpoints run these in a worker thread. Order of an instruction:
language service -> robot -> publish; of an episode: every check, embedding, then
reset -> set_instruction -> start -> publish. A request refused at any check changes nothing.
"""

from __future__ import annotations

import time
import uuid

from bivla.messages import (
    ControlAction,
    ControlRequest,
    EmbedReply,
    Instruction,
    RobotMode,
    RobotStatus,
)
from services.gateway.deps import Context
from services.gateway.errors import ServiceUnavailable
from services.gateway.models import ControlOut, EpisodeIn, InstructionOut
from services.gateway.zenoh_bridge import ZenohBridge


def require_alive(context: Context, service: str, instance: str | None = None) -> None:
    """Raises :class:`ServiceUnavailable` unless ``service`` (``instance``) has a token."""
    if not context.services.has_token(service, instance):
        which = service if instance is None else f"{service} {instance!r}"
        raise ServiceUnavailable(service, f"no liveliness token of {which} on the network")


def _embed(context: Context, text: str) -> tuple[str, EmbedReply]:
    """A new instruction id and the embedding of ``text`` (fails fast without a token)."""
    require_alive(context, "language")
    return uuid.uuid4().hex[:12], context.need_bridge().embed(text)


def _set_instruction(
    bridge: ZenohBridge, robot: str, text: str, instruction_id: str, reply: EmbedReply
) -> None:
    request = ControlRequest(
        text=text, embedding=reply.vectors[0], encoder=reply.encoder, instruction_id=instruction_id
    )
    bridge.control(robot, ControlAction.SET_INSTRUCTION, request)


def _announce(bridge: ZenohBridge, robot: str, text: str, instruction_id: str) -> None:
    bridge.publish_instruction(
        Instruction(id=instruction_id, text=text, robot=robot, wall_time=time.time())
    )


def give_instruction(context: Context, robot: str, text: str) -> InstructionOut:
    """Embed ``text``, set it on ``robot``, then publish it on ``bivla/operator/instruction``."""
    bridge = context.need_bridge()
    require_alive(context, "robot", robot)
    instruction_id, reply = _embed(context, text)
    _set_instruction(bridge, robot, text, instruction_id, reply)
    _announce(bridge, robot, text, instruction_id)
    return InstructionOut(
        id=instruction_id, text=text, encoder=reply.encoder, dim=reply.dim, robot=robot
    )


def start_episode(context: Context, robot: str, body: EpisodeIn) -> ControlOut:
    """Reset the scene, set the instruction if one is given, and start the episode."""
    bridge = context.need_bridge()
    require_alive(context, "robot", robot)
    if body.mode == "autonomous":
        require_alive(context, "policy")
    embedded = None if body.instruction is None else _embed(context, body.instruction)
    reset = ControlRequest(
        task=body.task, condition=body.condition, seed=body.seed, time_limit=body.time_limit
    )
    bridge.control(robot, ControlAction.RESET, reset)
    instruction = None
    if embedded is not None and body.instruction is not None:
        instruction_id, reply = embedded
        _set_instruction(bridge, robot, body.instruction, instruction_id, reply)
        instruction = InstructionOut(
            id=instruction_id,
            text=body.instruction,
            encoder=reply.encoder,
            dim=reply.dim,
            robot=robot,
        )
    started = bridge.control(robot, ControlAction.START, ControlRequest(mode=RobotMode(body.mode)))
    if instruction is not None:
        _announce(bridge, robot, instruction.text, instruction.id)
    return ControlOut(ok=True, action="start", status=started.status, instruction=instruction)


def robot_action(context: Context, robot: str, action: ControlAction) -> ControlOut:
    """A single control action (stop, e-stop, clear fault) on ``robot``."""
    bridge = context.need_bridge()
    reply = bridge.control(robot, action)
    return ControlOut(ok=True, action=action.value, status=reply.status)


def current_status(context: Context, robot: str) -> RobotStatus:
    """The robot's status, at most ``status_max_age_s`` old (one query for many readers).

    Raises:
        GatewayError: the robot did not answer (see :meth:`ZenohBridge.control`).
    """
    bridge = context.need_bridge()
    cache = context.statuses
    with cache.lock(robot):
        cached, _ = cache.get(robot)
        if cached is None:
            timeout = context.settings.status_timeout_s
            cached = bridge.control(robot, ControlAction.STATUS, None, timeout).status
        return cached
