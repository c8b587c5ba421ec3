"""Every Zenoh key expression of the system, defined once.

Services build keys only through the functions here (``keys.joints("omx0")``), never by spelling
strings. :data:`TOPICS` describes each key (kind, message types, who publishes and who listens)
for ``bivla topics`` and the README's table.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass
from typing import Final

from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    Empty,
    EpisodeList,
    Event,
    Frame,
    Heartbeat,
    Instruction,
    JointSample,
    Message,
    Observation,
    RecorderStatus,
)

ROOT: Final = "bivla"
DEFAULT_ROBOT: Final = "omx0"
CAMERAS: Final = ("overhead", "gripper")
SERVICES: Final = ("router", "robot", "policy", "language", "recorder", "gateway")

_SEGMENT = re.compile(r"^[A-Za-z0-9_.\-]+$")


class KeyKind(enum.StrEnum):
    PUB = "pub"
    QUERYABLE = "queryable"
    LIVELINESS = "liveliness"


def segment(value: str, what: str) -> str:
    """Check one key segment (robot id, service, camera): letters, digits, ``_ . -`` only.

    Raises:
        ValueError: the value is empty or holds ``/``, wildcards or other reserved characters.
    """
    if not isinstance(value, str) or not _SEGMENT.fullmatch(value):
        raise ValueError(
            f"{what} {value!r} is not a valid key segment (use letters, digits, _ . -)"
        )
    return value


def joints(robot: str = DEFAULT_ROBOT) -> str:
    return f"{ROOT}/{segment(robot, 'robot')}/joints"


def camera(camera_name: str, robot: str = DEFAULT_ROBOT) -> str:
    if camera_name not in CAMERAS:
        raise ValueError(f"unknown camera {camera_name!r}; cameras are {', '.join(CAMERAS)}")
    return f"{ROOT}/{segment(robot, 'robot')}/camera/{camera_name}"


def events(robot: str = DEFAULT_ROBOT) -> str:
    return f"{ROOT}/{segment(robot, 'robot')}/events"


def control(action: ControlAction | str, robot: str = DEFAULT_ROBOT) -> str:
    return f"{ROOT}/{segment(robot, 'robot')}/control/{ControlAction(action).value}"


def control_all(robot: str = DEFAULT_ROBOT) -> str:
    """Every control action of one robot: ``bivla/{robot}/control/*`` (the robot serves this)."""
    return f"{ROOT}/{segment(robot, 'robot')}/control/*"


def action_of_control_key(key: str) -> str:
    """``bivla/omx0/control/reset`` -> ``reset``."""
    return key.rsplit("/", 1)[-1]


def robot_wildcard(robot: str = DEFAULT_ROBOT) -> str:
    """Everything one robot publishes: ``bivla/{robot}/**``."""
    return f"{ROOT}/{segment(robot, 'robot')}/**"


INSTRUCTION: Final = f"{ROOT}/operator/instruction"
LANGUAGE_EMBED: Final = f"{ROOT}/language/embed"
POLICY_CHUNK: Final = f"{ROOT}/policy/chunk"
RECORDER_STATUS: Final = f"{ROOT}/recorder/status"
RECORDER_EPISODES: Final = f"{ROOT}/recorder/episodes"
ALIVE_ALL: Final = f"{ROOT}/alive/**"
HEARTBEAT_ALL: Final = f"{ROOT}/heartbeat/**"


def alive(service: str, instance: str | None = None) -> str:
    """Liveliness token key of a service (``bivla/alive/policy`` or ``bivla/alive/policy/<id>``)."""
    base = f"{ROOT}/alive/{segment(service, 'service')}"
    return base if instance is None else f"{base}/{segment(instance, 'instance')}"


def alive_any(service: str) -> str:
    """Every token of a service, whatever its instance: ``bivla/alive/{service}/**``."""
    return f"{ROOT}/alive/{segment(service, 'service')}/**"


def heartbeat(service: str, instance: str | None = None) -> str:
    base = f"{ROOT}/heartbeat/{segment(service, 'service')}"
    return base if instance is None else f"{base}/{segment(instance, 'instance')}"


def service_of_alive_key(key: str) -> str | None:
    """``bivla/alive/policy/abc`` -> ``policy``; ``None`` for a key that is not a token key."""
    parts = key.split("/")
    if len(parts) >= 3 and parts[0] == ROOT and parts[1] == "alive":
        return parts[2]
    return None


@dataclass(frozen=True)
class KeySpec:
    """Documentation of one key expression.

    Attributes:
        template: the key with ``{robot}``, ``{camera}``, ``{action}`` or ``{service}`` holes.
        kind: pub, queryable or liveliness.
        message: payload type (for a queryable: the request).
        reply: reply type of a queryable.
        publisher: the service that publishes or serves it.
        subscribers: who listens or queries.
        rate: how often.
        description: one line.
    """

    template: str
    kind: KeyKind
    message: type[Message] | None
    reply: type[Message] | None
    publisher: str
    subscribers: tuple[str, ...]
    rate: str
    description: str

    @property
    def payload(self) -> str:
        def name(t: type[Message] | None) -> str:
            return "-" if t is None else t.__name__

        return (
            name(self.message)
            if self.reply is None
            else f"{name(self.message)} -> {name(self.reply)}"
        )


_R = f"{ROOT}/{{robot}}"
_CONTROL_ACTIONS = ", ".join(a.value for a in ControlAction)
TOPICS: Final[tuple[KeySpec, ...]] = (
    KeySpec(
        f"{_R}/joints",
        KeyKind.PUB,
        JointSample,
        None,
        "robot",
        ("recorder", "gateway", "tools"),
        "1 kHz",
        "leader and follower angle, velocity, torque every control tick",
    ),
    KeySpec(
        f"{_R}/camera/{{camera}}",
        KeyKind.PUB,
        Frame,
        None,
        "robot",
        ("recorder", "gateway"),
        "100 Hz sim time",
        f"camera images ({', '.join(CAMERAS)}), JPEG or raw RGB",
    ),
    KeySpec(
        f"{_R}/events",
        KeyKind.PUB,
        Event,
        None,
        "robot",
        ("recorder", "gateway", "tools"),
        "on change",
        "episode lifecycle, task phases, outcome, mode changes, faults",
    ),
    KeySpec(
        f"{_R}/control/{{action}}",
        KeyKind.QUERYABLE,
        ControlRequest,
        ControlReply,
        "robot",
        ("gateway", "tools"),
        "on demand",
        f"actions: {_CONTROL_ACTIONS}",
    ),
    KeySpec(
        INSTRUCTION,
        KeyKind.PUB,
        Instruction,
        None,
        "gateway",
        ("tools",),
        "on demand",
        "operator instruction (id + text), after the robot took it with its embedding",
    ),
    KeySpec(
        LANGUAGE_EMBED,
        KeyKind.QUERYABLE,
        EmbedRequest,
        EmbedReply,
        "language",
        ("gateway", "robot", "tools"),
        "on demand",
        "texts -> L2-normalised vectors + encoder name: where every instruction is embedded",
    ),
    KeySpec(
        POLICY_CHUNK,
        KeyKind.QUERYABLE,
        Observation,
        ActionChunk,
        "policy",
        ("robot",),
        "about 10 Hz",
        "observation -> chunk of k x 15 leader values",
    ),
    KeySpec(
        RECORDER_STATUS,
        KeyKind.QUERYABLE,
        Empty,
        RecorderStatus,
        "recorder",
        ("gateway", "tools"),
        "on demand",
        "is it recording, episodes written, drops",
    ),
    KeySpec(
        RECORDER_EPISODES,
        KeyKind.QUERYABLE,
        Empty,
        EpisodeList,
        "recorder",
        ("gateway", "tools"),
        "on demand",
        "complete episodes on disk",
    ),
    KeySpec(
        f"{ROOT}/heartbeat/{{service}}",
        KeyKind.PUB,
        Heartbeat,
        None,
        "every service",
        ("gateway", "launcher"),
        "2 Hz",
        "progress heartbeat: reveals a hung process",
    ),
    KeySpec(
        f"{ROOT}/alive/{{service}}",
        KeyKind.LIVELINESS,
        None,
        None,
        "every service",
        ("gateway", "launcher"),
        "while up",
        "liveliness token: up/down detection",
    ),
)
