"""Messages of the robot service: joint samples, camera frames, events and control."""

from __future__ import annotations

import enum
from dataclasses import field
from typing import Annotated, Final

import numpy as np

from bivla.joints import N_JOINTS
from bivla.messages.base import Message, message
from bivla.messages.fields import ArraySpec, InvalidMessageError

MAX_STATE_ABS: Final = 1e6
"""Largest magnitude of a joint-state value a policy is sent or sends (rad, rad/s, N*m; m, m/s,
N): far beyond any joint, small enough that a model's arithmetic on it cannot overflow."""
MAX_EMBEDDING_DIM: Final = 4096
"""Largest text-embedding dimension ``D``."""
MAX_PIXELS: Final = 4096 * 4096
"""Largest frame, ``width * height``."""

JointStateArray = Annotated[np.ndarray, ArraySpec("float64", (3, N_JOINTS))]
"""``(3, 5)`` float64: rows angle (rad; m for the gripper), velocity (rad/s; m/s), torque
(N*m; N); columns joint1..joint4, gripper (see :mod:`bivla.joints`)."""

EmbeddingArray = Annotated[np.ndarray, ArraySpec("float32", (None,), (MAX_EMBEDDING_DIM,))]
"""``(D,)`` float32 text embedding, L2-normalised by the language service;
``D <= MAX_EMBEDDING_DIM``."""


class RobotMode(enum.StrEnum):
    """Controller mode. ``fault`` is latched until a clear-fault request."""

    HOLD = "hold"
    TELEOP = "teleop"
    AUTONOMOUS = "autonomous"
    FAULT = "fault"


class Phase(enum.StrEnum):
    """Task phases the judge reports, in order."""

    PICK = "pick"
    MOVE = "move"
    PLACE = "place"


class Outcome(enum.StrEnum):
    """How an episode ended."""

    SUCCESS = "success"
    DROPPED = "dropped"
    TIMEOUT = "timeout"
    STOPPED = "stopped"
    FAULT = "fault"


class FrameEncoding(enum.StrEnum):
    JPEG = "jpeg"
    RAW = "raw"


@message
class JointSample(Message):
    """One 1 kHz control tick, published on ``bivla/{robot}/joints``.

    Attributes:
        time: simulation time, s.
        seq: tick counter since the robot started (gaps mean lost samples).
        mode: controller mode during this tick.
        leader: leader joint state, ``(3, 5)``; torques are observer estimates.
        follower: follower joint state, ``(3, 5)``; torques are observer estimates.
        episode: id of the running episode, or ``None`` between episodes.
        wall_time: Unix time the tick produced the sample, s (end-to-end latency; 0 if unknown).
    """

    TYPE = "joint_sample"
    time: float
    seq: int
    mode: RobotMode
    leader: JointStateArray
    follower: JointStateArray
    episode: str | None = None
    wall_time: float = 0.0


@message
class Frame(Message):
    """One camera image, published on ``bivla/{robot}/camera/{camera}``.

    Attributes:
        time: simulation time of the render, s.
        seq: frame counter of this camera.
        camera: camera name (``overhead`` or ``gripper``).
        encoding: ``jpeg`` (``data`` is a JPEG file) or ``raw`` (RGB uint8, row-major
            ``(height, width, 3)``).
        width, height: image size, px (``width * height <= MAX_PIXELS``).
        data: the image bytes (raw: exactly ``width * height * 3``).
        episode: id of the running episode, or ``None``.
    """

    TYPE = "frame"
    time: float
    seq: int
    camera: str
    encoding: FrameEncoding
    width: int
    height: int
    data: bytes
    episode: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.width <= 0 or self.height <= 0:
            raise InvalidMessageError(
                f"Frame: size must be positive, got {self.width}x{self.height}"
            )
        if self.width * self.height > MAX_PIXELS:
            raise InvalidMessageError(
                f"Frame: {self.width}x{self.height} is more than {MAX_PIXELS} pixels (4096x4096)"
            )
        expected = self.width * self.height * 3
        if self.encoding is FrameEncoding.RAW and len(self.data) != expected:
            raise InvalidMessageError(
                f"Frame.data: raw {self.width}x{self.height} RGB needs {expected} bytes, "
                f"got {len(self.data)}"
            )


class EventKind(enum.StrEnum):
    RESET = "reset"
    EPISODE_STARTED = "episode_started"
    PHASE = "phase"
    EPISODE_ENDED = "episode_ended"
    MODE_CHANGED = "mode_changed"
    FAULT = "fault"
    FAULT_CLEARED = "fault_cleared"
    WATCHDOG = "watchdog"
    INSTRUCTION = "instruction"


@message
class Event(Message):
    """Episode lifecycle, task phases, mode changes and faults, on ``bivla/{robot}/events``.

    Attributes:
        time: simulation time, s.
        wall_time: Unix time of the event, s.
        robot: robot id.
        kind: what happened.
        episode: episode id, when the event belongs to one.
        phase: the phase reached (``kind == phase``).
        outcome: how the episode ended (``kind == episode_ended``).
        mode: the new mode (``kind == mode_changed``).
        reason: human-readable cause (faults, watchdog, stop).
        detail: extra scalar facts (task, condition, seed, ...).
    """

    TYPE = "event"
    time: float
    wall_time: float
    robot: str
    kind: EventKind
    episode: str | None = None
    phase: Phase | None = None
    outcome: Outcome | None = None
    mode: RobotMode | None = None
    reason: str = ""
    detail: dict[str, str | int | float | bool] = field(default_factory=dict)


class ControlAction(enum.StrEnum):
    """The robot's control queryables: ``bivla/{robot}/control/{action}``."""

    RESET = "reset"
    START = "start"
    STOP = "stop"
    ESTOP = "estop"
    CLEAR_FAULT = "clear_fault"
    SET_INSTRUCTION = "set_instruction"
    STATUS = "status"


@message
class ControlRequest(Message):
    """Payload of a control query; which fields matter depends on the action (in the key).

    Attributes:
        task, condition, seed: for ``reset``: task name, condition name, scene seed (>= 0).
        time_limit: for ``reset``: episode time limit in sim seconds (> 0; default the task's).
        mode: for ``start``: ``teleop`` (scripted operator) or ``autonomous`` (policy).
        text: for ``set_instruction``: the instruction.
        embedding: for ``set_instruction``: its embedding, ``(D,)``; if absent the robot asks the
            language service.
        encoder: the encoder that made ``embedding``.
        instruction_id: id of the operator instruction this came from.
    """

    TYPE = "control_request"
    task: str | None = None
    condition: str | None = None
    seed: int | None = None
    time_limit: float | None = None
    mode: RobotMode | None = None
    text: str | None = None
    embedding: EmbeddingArray | None = None
    encoder: str | None = None
    instruction_id: str | None = None


@message
class RobotStatus(Message):
    """The robot's state as seen by operators.

    Attributes:
        robot: robot id. mode: controller mode. clock: ``realtime`` or ``lockstep``.
        sim_time: simulation time, s.
        task, condition, seed: the scene loaded by the last reset.
        episode: running episode id. phase: last phase reached in it.
        instruction: current instruction text. encoder: encoder of its embedding.
        last_outcome: outcome of the previous episode. fault_reason: why ``fault`` latched.
        policy_model: model id of the last action chunk received.
    """

    TYPE = "robot_status"
    robot: str
    mode: RobotMode
    clock: str
    sim_time: float
    task: str | None = None
    condition: str | None = None
    seed: int | None = None
    episode: str | None = None
    phase: Phase | None = None
    instruction: str | None = None
    encoder: str | None = None
    last_outcome: Outcome | None = None
    fault_reason: str | None = None
    policy_model: str | None = None


@message
class ControlReply(Message):
    """Reply to every control query: an ack with the resulting state, or why it was refused.

    Attributes:
        ok: the request was carried out.
        action: the action asked for.
        status: the robot's state after the request (unchanged when refused).
        error: why it was refused (``ok`` is False).
        code: kind of refusal: ``bad_request`` (a value), ``busy`` (an episode runs),
            ``conflict`` (wrong state for it), ``fault`` (fault latched), ``unavailable``
            (a service it needs did not answer).
    """

    TYPE = "control_reply"
    ok: bool
    action: ControlAction
    status: RobotStatus
    error: str | None = None
    code: str | None = None
