"""What the gateway keeps between requests: latest camera frames, services seen, event fan-out.

Pure Python: no zenoh. The bridge's worker threads write frames and presence under a lock;
events are handed to the event loop (``loop.call_soon_threadsafe``) and fanned out there to
every SSE client through a bounded queue of its own, so a slow client only loses its own
oldest events and never slows the others or the robot.

Every table is bounded: frames of cameras that are not :data:`~bivla.keys.CAMERAS` and
presence of services the table was not built for are dropped and counted (``dropped``), and a
service keeps at most :data:`MAX_INSTANCES` instances.
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import itertools
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Final

from bivla.keys import CAMERAS

MAX_INSTANCES: Final = 64
"""Instances (liveliness tokens, heartbeats) the gateway keeps per service."""


@dataclass(frozen=True)
class StoredFrame:
    """The latest encoded :class:`~bivla.messages.Frame` of one camera, as it came off the
    bus: decoding waits until someone asks for the image (most frames are never looked at).

    Attributes:
        robot, camera: where it came from.
        payload: the message bytes.
        received_at: Unix time it arrived, s.
        number: how many frames this store took before it (tells a new frame from the last).
    """

    robot: str
    camera: str
    payload: bytes
    received_at: float
    number: int = 0


class FrameStore:
    """Latest frame per robot and camera; thread-safe. The robots are those the gateway
    subscribes to; a frame of any camera but ``cameras`` is dropped and counted."""

    def __init__(self, cameras: Iterable[str] = CAMERAS) -> None:
        self._cameras = frozenset(cameras)
        self._frames: dict[tuple[str, str], StoredFrame] = {}
        self._count = 0
        self.dropped = 0
        """Frames of unknown cameras dropped."""
        self._lock = threading.Lock()

    def put(self, frame: StoredFrame) -> None:
        with self._lock:
            if frame.camera not in self._cameras:
                self.dropped += 1
                return
            self._count += 1
            self._frames[frame.robot, frame.camera] = dataclasses.replace(frame, number=self._count)

    def get(self, robot: str, camera: str) -> StoredFrame | None:
        with self._lock:
            return self._frames.get((robot, camera))


@dataclass
class ServiceSeen:
    """One service as the gateway sees it: liveliness tokens and its latest heartbeats."""

    tokens: set[str] = field(default_factory=set)
    heartbeats: dict[str, tuple[float, float, str]] = field(default_factory=dict)
    """instance -> (received_at, stalled_s, state)"""


class ServiceTable:
    """Liveliness tokens and heartbeats of ``services``; thread-safe. What names another
    service, or a token beyond :data:`MAX_INSTANCES` of one, is dropped and counted; beyond
    :data:`MAX_INSTANCES` heartbeats of one service, the oldest is forgotten."""

    def __init__(self, services: tuple[str, ...]) -> None:
        self._services = {name: ServiceSeen() for name in services}
        self.dropped = 0
        """Tokens and heartbeats dropped (unknown service, too many instances)."""
        self._lock = threading.Lock()

    def token(self, service: str, key: str, alive: bool) -> None:
        with self._lock:
            seen = self._services.get(service)
            if seen is None or (alive and key not in seen.tokens and _full(seen.tokens)):
                self.dropped += 1
            elif alive:
                seen.tokens.add(key)
            else:
                seen.tokens.discard(key)

    def heartbeat(self, service: str, instance: str, stalled_s: float, state: str) -> None:
        with self._lock:
            seen = self._services.get(service)
            if seen is None:
                self.dropped += 1
                return
            beats = seen.heartbeats
            if instance not in beats and _full(beats):
                del beats[min(beats, key=lambda name: beats[name][0])]  # the oldest
            beats[instance] = (time.time(), stalled_s, state)

    def has_token(self, service: str, instance: str | None = None) -> bool:
        """Whether ``service`` has a token (for ``instance``: ``bivla/alive/{service}/{it}``)."""
        with self._lock:
            seen = self._services.get(service)
            if seen is None:
                return False
            if instance is None:
                return bool(seen.tokens)
            return any(key.split("/")[3:4] == [instance] for key in seen.tokens)

    def snapshot(self, stall_s: float, now: float | None = None) -> dict[str, dict[str, Any]]:
        """Per service: ``alive``, ``instances``, ``stalled`` and the freshest heartbeat."""
        now = time.time() if now is None else now
        with self._lock:
            return {name: _describe(seen, stall_s, now) for name, seen in self._services.items()}


def _full(instances: set[str] | dict[str, Any]) -> bool:
    return len(instances) >= MAX_INSTANCES


def _describe(seen: ServiceSeen, stall_s: float, now: float) -> dict[str, Any]:
    beats = sorted(seen.heartbeats.values(), reverse=True)
    latest = beats[0] if beats else None
    age = None if latest is None else round(now - latest[0], 3)
    stalled = latest is not None and (age > stall_s or latest[1] > stall_s)
    return {
        "alive": bool(seen.tokens),
        "instances": len(seen.tokens),
        "stalled": bool(seen.tokens) and stalled,
        "heartbeat_age_s": age,
        "stalled_s": None if latest is None else round(latest[1], 3),
        "state": None if latest is None else latest[2],
    }


@dataclass(frozen=True)
class SseItem:
    """One server-sent event: ``event`` name, JSON-able ``data`` and a sequence ``id``."""

    id: int
    event: str
    data: dict[str, Any]


class Listener:
    """One SSE client's bounded queue; when full, the oldest item is dropped and counted."""

    def __init__(self, capacity: int, joints: bool) -> None:
        self.queue: asyncio.Queue[SseItem] = asyncio.Queue(capacity)
        self.joints = joints
        self.dropped = 0

    def offer(self, item: SseItem) -> None:
        if self.queue.full():
            self.queue.get_nowait()
            self.dropped += 1
        self.queue.put_nowait(item)


class EventHub:
    """Fan-out of events to listeners. Every method runs on the event loop's thread."""

    def __init__(self, capacity: int, history: int = 64) -> None:
        self._capacity = capacity
        self._listeners: set[Listener] = set()
        self._ids = itertools.count(1)
        self.recent: collections.deque[SseItem] = collections.deque(maxlen=history)
        self.published = 0

    def listen(self, joints: bool = False) -> Listener:
        listener = Listener(self._capacity, joints)
        self._listeners.add(listener)
        return listener

    def leave(self, listener: Listener) -> None:
        self._listeners.discard(listener)

    @property
    def listeners(self) -> int:
        return len(self._listeners)

    def publish(self, event: str, data: dict[str, Any]) -> SseItem:
        """Give ``data`` to every listener (``joints`` items only to those that asked)."""
        item = SseItem(next(self._ids), event, data)
        self.published += 1
        if event != "joints":
            self.recent.append(item)
        for listener in self._listeners:
            if event != "joints" or listener.joints:
                listener.offer(item)
        return item


class StatusCache:
    """The robots' latest :class:`RobotStatus`-like values, for at most ``max_age`` s.

    ``GET /status`` under load would otherwise put one query per request into the robot's
    1 kHz loop. A robot event invalidates its entry (the state changed); a value fetched
    while an invalidation happened is not stored (it may predate the change). Thread-safe;
    :meth:`lock` serialises the fetches of one robot so concurrent misses share one query.
    """

    def __init__(self, max_age: float) -> None:
        self.max_age = max_age
        self._entries: dict[str, tuple[float, Any]] = {}
        self._generation: dict[str, int] = collections.defaultdict(int)
        self._locks: dict[str, threading.Lock] = collections.defaultdict(threading.Lock)
        self._lock = threading.Lock()

    def lock(self, robot: str) -> threading.Lock:
        with self._lock:
            return self._locks[robot]

    def get(self, robot: str) -> tuple[Any, int]:
        """``(value or None, generation)``: pass the generation back to :meth:`put`."""
        with self._lock:
            entry = self._entries.get(robot)
            fresh = entry is not None and time.monotonic() - entry[0] <= self.max_age
            return (entry[1] if fresh else None), self._generation[robot]

    def put(self, robot: str, value: Any, generation: int | None = None) -> None:
        """Store ``value`` unless the entry was invalidated since ``generation``."""
        with self._lock:
            if generation is None or generation == self._generation[robot]:
                self._entries[robot] = (time.monotonic(), value)

    def invalidate(self, robot: str) -> None:
        with self._lock:
            self._generation[robot] += 1
            self._entries.pop(robot, None)
