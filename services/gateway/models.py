"""Request and response bodies of the HTTP API (pydantic), and message -> JSON helpers.

The robot's state is the core's :class:`~bivla.messages.RobotStatus` itself: pydantic reads the
dataclass's fields, so a field added there is in ``/status`` and every control reply (and in
``/openapi.json``) without a second definition here; enums travel as their strings.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from bivla.messages import Event, JointSample, RobotStatus
from services.gateway.catalog import MAX_TEXT, check_task, check_text

_STRICT = ConfigDict(extra="forbid")
SEED_MAX = 2**31 - 1


class InstructionIn(BaseModel):
    """An operator instruction for one robot."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"text": "put ball upward"}]}
    )
    text: str = Field(description=f"1..{MAX_TEXT} printable characters", max_length=MAX_TEXT)
    robot: str | None = Field(None, description="robot id; default: the gateway's first robot")

    @field_validator("text")
    @classmethod
    def _text(cls, value: str) -> str:
        return check_text(value)


class InstructionOut(BaseModel):
    id: str = Field(description="instruction id (also in the robot's instruction event)")
    text: str
    encoder: str = Field(description="encoder that embedded the text")
    dim: int = Field(description="embedding size")
    robot: str


class EpisodeIn(BaseModel):
    """Reset the scene, optionally set an instruction, and start an episode."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,  # time_limit: NaN is "not a finite number", not "not > 0"
        json_schema_extra={"examples": [{"task": "two-target", "condition": "up", "seed": 0}]},
    )
    task: str = Field(description="two-target, two-source or three-ball", max_length=64)
    condition: str = Field(description="up or down", max_length=64)
    seed: int = Field(0, ge=0, le=SEED_MAX, description="scene randomisation seed")
    time_limit: float | None = Field(
        None, gt=0, le=600, description="episode time limit, sim s (default: the task's)"
    )
    mode: Literal["teleop", "autonomous"] = "teleop"
    robot: str | None = Field(None, max_length=64)
    instruction: str | None = Field(
        None, max_length=MAX_TEXT, description="instruction for this episode (embedded first)"
    )

    @field_validator("instruction")
    @classmethod
    def _instruction(cls, value: str | None) -> str | None:
        return None if value is None else check_text(value)

    @model_validator(mode="after")
    def _known_task(self) -> EpisodeIn:
        check_task(self.task, self.condition)
        return self


class RobotRef(BaseModel):
    """Which robot a bodiless action (stop, e-stop, clear fault) is for."""

    model_config = _STRICT
    robot: str | None = Field(None, max_length=64)


class ControlOut(BaseModel):
    ok: bool
    action: str
    status: RobotStatus
    instruction: InstructionOut | None = None


class ServiceOut(BaseModel):
    alive: bool
    instances: int
    stalled: bool
    heartbeat_age_s: float | None
    stalled_s: float | None
    state: str | None


class StatusOut(BaseModel):
    robot: RobotStatus | None = Field(description="null when the robot did not answer")
    robot_error: str | None = None
    services: dict[str, ServiceOut]
    policy_model: str | None = Field(
        None, description="model id of the last action chunk the robot received (null before)"
    )
    last_event: dict[str, Any] | None = None


class HealthOut(BaseModel):
    status: Literal["ok"]
    zenoh: bool
    sse_clients: int
    dropped_presence: int = Field(
        description="liveliness tokens and heartbeats dropped: an unknown service name, or "
        "more instances of one service than the gateway keeps"
    )
    dropped_frames: int = Field(description="camera frames dropped: an unknown camera name")


def event_data(event: Event) -> dict[str, Any]:
    """An :class:`Event` as JSON-able values, for SSE."""
    return {
        "time": event.time,
        "wall_time": event.wall_time,
        "robot": event.robot,
        "kind": event.kind.value,
        "episode": event.episode,
        "phase": None if event.phase is None else event.phase.value,
        "outcome": None if event.outcome is None else event.outcome.value,
        "mode": None if event.mode is None else event.mode.value,
        "reason": event.reason,
        "detail": dict(event.detail),
    }


def joint_data(sample: JointSample) -> dict[str, Any]:
    """A :class:`JointSample`'s angles (row 0), for the page's plot."""
    return {
        "time": sample.time,
        "seq": sample.seq,
        "mode": sample.mode.value,
        "leader": [round(float(v), 4) for v in sample.leader[0]],
        "follower": [round(float(v), 4) for v in sample.follower[0]],
    }
