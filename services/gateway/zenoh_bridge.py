"""The gateway's Zenoh side: subscriptions feeding :mod:`.state`, and blocking requests.

Events and heartbeats arrive on :class:`~bivla.bus.Subscription` worker threads; frames
(stored undecoded), liveliness tokens and joints (only the forwarded ones decoded) on zenoh's
own callbacks, which just copy and return. Presence and frames go into thread-safe stores;
events and downsampled joints are handed to the event loop through ``emit`` (built on
``loop.call_soon_threadsafe``). The request methods block; endpoints call them in a worker
thread.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh

from bivla import keys
from bivla.bus import Received, Subscription, request
from bivla.codec import decode, encode
from bivla.errors import DecodeError, NoReplyError, RemoteError
from bivla.messages import (
    ControlAction,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    Event,
    Heartbeat,
    Instruction,
    JointSample,
)
from services.gateway.errors import BadRemoteReply, Refused, ServiceUnavailable, refusal
from services.gateway.models import event_data, joint_data
from services.gateway.settings import GatewaySettings
from services.gateway.state import FrameStore, ServiceTable, StatusCache, StoredFrame

log = logging.getLogger(__name__)
Emit = Callable[[str, dict[str, Any]], None]
_UNAVAILABLE_CODES = ("busy", "unavailable", "internal")


class ZenohBridge:
    """Everything the gateway hears and asks on the bus, for one open session."""

    def __init__(
        self,
        session: zenoh.Session,
        settings: GatewaySettings,
        frames: FrameStore,
        services: ServiceTable,
        statuses: StatusCache,
        emit: Emit,
    ) -> None:
        self._session = session
        self._settings = settings
        self._frames = frames
        self._services = services
        self._statuses = statuses
        self._emit = emit
        self._last_joints = 0.0
        self._instructions = session.declare_publisher(keys.INSTRUCTION)
        self._tokens = session.liveliness().declare_subscriber(
            keys.ALIVE_ALL, self._on_token, history=True
        )
        self._subs = [Subscription(session, keys.HEARTBEAT_ALL, self._on_heartbeat, Heartbeat)]
        # Frames (200/s) and joints (1 kHz) stay raw on zenoh's thread: a frame is decoded
        # only when someone asks for it, and only the joint samples forwarded are decoded.
        self._raw = [
            session.declare_subscriber(keys.joints(settings.default_robot), self._on_joints)
        ]
        for robot in settings.robots:
            self._subs.append(Subscription(session, keys.events(robot), self._on_event, Event))
            camera_key = f"{keys.ROOT}/{robot}/camera/*"
            self._raw.append(session.declare_subscriber(camera_key, self._on_frame))

    # -- what the gateway hears (worker threads) -------------------------------------------
    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        service = keys.service_of_alive_key(key)
        if service is not None:
            self._services.token(service, key, sample.kind == zenoh.SampleKind.PUT)

    def _on_heartbeat(self, received: Received) -> None:
        beat: Heartbeat = received.message
        self._services.heartbeat(beat.service, beat.instance, beat.stalled_s, beat.state)

    def _on_event(self, received: Received) -> None:
        self._statuses.invalidate(received.message.robot)
        data = event_data(received.message)
        data["gateway_time"] = received.received_at
        self._emit(data["kind"], data)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")  # bivla/{robot}/camera/{camera}
        self._frames.put(StoredFrame(parts[1], parts[3], sample.payload.to_bytes(), time.time()))

    def _on_joints(self, sample: zenoh.Sample) -> None:
        now = time.time()
        if now - self._last_joints < 1.0 / self._settings.joints_hz:
            return
        self._last_joints = now
        try:
            joint_sample = decode(sample.payload.to_bytes(), JointSample)
        except DecodeError as exc:
            log.warning("skipping a malformed joint sample: %s", exc)
            return
        self._emit("joints", joint_data(joint_sample))

    # -- what the gateway asks (blocking; call from a worker thread) -----------------------
    def control(
        self,
        robot: str,
        action: ControlAction,
        message: ControlRequest | None = None,
        timeout: float | None = None,
    ) -> ControlReply:
        """One control request; a refusal raises :class:`Refused`.

        Raises:
            ServiceUnavailable: no robot ``robot`` answered, or it was too busy.
            Refused: the robot answered ``ok=False`` (409 or 422 with its reason).
            BadRemoteReply: the reply was an unexpected error or undecodable.
        """
        timeout = self._settings.control_timeout_s if timeout is None else timeout
        message = message or ControlRequest()
        _, generation = self._statuses.get(robot)
        try:
            reply = request(
                self._session, keys.control(action, robot), message, ControlReply, timeout
            )
        except NoReplyError as exc:
            raise ServiceUnavailable("robot", f"robot {robot!r} did not answer ({exc})") from None
        except RemoteError as exc:
            raise _remote("robot", exc) from None
        except DecodeError as exc:
            raise BadRemoteReply(f"robot {robot!r} sent an undecodable reply: {exc}") from None
        self._statuses.put(robot, reply.status, generation)
        if not reply.ok:
            raise _robot_refusal(reply)
        return reply

    def embed(self, text: str) -> EmbedReply:
        """Embed one text with the language service.

        Raises:
            ServiceUnavailable: the language service did not answer or failed.
            Refused: it rejected the text (422).
        """
        try:
            return request(
                self._session,
                keys.LANGUAGE_EMBED,
                EmbedRequest(texts=[text]),
                EmbedReply,
                self._settings.language_timeout_s,
            )
        except NoReplyError as exc:
            raise ServiceUnavailable("language", str(exc)) from None
        except RemoteError as exc:
            raise _remote("language", exc) from None
        except DecodeError as exc:
            raise BadRemoteReply(f"the language service sent an undecodable reply: {exc}") from None

    def publish_instruction(self, instruction: Instruction) -> None:
        self._instructions.put(encode(instruction))

    def close(self) -> None:
        for raw in self._raw:
            raw.undeclare()
        for sub in self._subs:
            sub.close(0.5)
        self._tokens.undeclare()
        self._instructions.undeclare()


def _remote(service: str, exc: RemoteError) -> ServiceUnavailable | Refused | BadRemoteReply:
    code = exc.code
    if code in _UNAVAILABLE_CODES:
        return ServiceUnavailable(service, str(exc))
    if code == "bad_request":
        return Refused(422, f"the {service} service refused the request: {exc}")
    return BadRemoteReply(f"the {service} service failed: {exc}")


def _robot_refusal(reply: ControlReply) -> Refused | ServiceUnavailable:
    error = reply.error or ""
    if reply.code == "unavailable" or "language service did not answer" in error:
        service = "language" if "language" in error else "policy"
        return ServiceUnavailable(service, error)
    return refusal(error, reply.code)
