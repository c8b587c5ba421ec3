"""The robot's Zenoh side: publishing off the tick path, policy and language links, control.

The loop thread only pushes messages into a bounded :class:`~bivla.bus.Inbox`; a publisher
thread encodes and puts them, so a slow network never makes a tick late (a full outbox drops
the oldest message and counts it).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import zenoh

from bivla import keys
from bivla.bus import Inbox, RequestError, request
from bivla.codec import encode
from bivla.errors import BivlaError, NoReplyError
from bivla.keys import CAMERAS
from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    Event,
    Frame,
    JointSample,
    Message,
    Observation,
    fit_text,
)

log = logging.getLogger(__name__)


class Outbox:
    """Publishes the robot's joints, frames and events from a thread of its own."""

    def __init__(self, session: zenoh.Session, robot: str, capacity: int = 50_000) -> None:
        # BLOCK everywhere: the recorder must get every sample and frame. Only this thread
        # waits on a congested network; the 1 kHz thread just fills the bounded inbox.
        block = zenoh.CongestionControl.BLOCK
        self._joints = session.declare_publisher(
            keys.joints(robot), congestion_control=block, express=True
        )
        self._events = session.declare_publisher(
            keys.events(robot),
            congestion_control=block,
            express=True,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )
        self._cameras = {
            name: session.declare_publisher(keys.camera(name, robot), congestion_control=block)
            for name in CAMERAS
        }
        # cameras someone subscribes to, kept by zenoh's matching listeners (no call into
        # zenoh on the loop thread)
        self._watched: set[str] = set()
        self._matching = [
            publisher.declare_matching_listener(self._matching_changed(name))
            for name, publisher in self._cameras.items()
        ]
        self._inbox: Inbox[Message] = Inbox(capacity)
        self.published = 0
        self._thread = threading.Thread(target=self._run, name="outbox", daemon=True)
        self._thread.start()

    def _matching_changed(self, camera: str) -> Callable[[zenoh.MatchingStatus], None]:
        def changed(status: zenoh.MatchingStatus) -> None:
            if status.matching:
                self._watched.add(camera)
            else:
                self._watched.discard(camera)

        return changed

    def frames_wanted(self) -> bool:
        """Whether a subscriber takes either camera's frames now (a recorder, a viewer)."""
        return bool(self._watched)

    @property
    def dropped(self) -> int:
        return self._inbox.stats.dropped

    def joints(self, sample: JointSample) -> None:
        self._inbox.push(sample)

    def frame(self, frame: Frame) -> None:
        self._inbox.push(frame)

    def event(self, event: Event) -> None:
        self._inbox.push(event)

    def _publisher(self, message: Message) -> zenoh.Publisher:
        if isinstance(message, JointSample):
            return self._joints
        if isinstance(message, Frame):
            return self._cameras[message.camera]
        return self._events

    def _run(self) -> None:
        while True:
            message = self._inbox.pop()
            if message is None:
                if self._inbox.closed:
                    return
                continue
            try:
                self._publisher(message).put(encode(message))
                self.published += 1
            except zenoh.ZError as exc:
                log.warning("could not publish a %s: %s", message.TYPE, exc)

    def close(self) -> None:
        """Publish what is queued (up to 2 s), then undeclare."""
        self._inbox.close()
        self._thread.join(2.0)
        for listener in self._matching:
            listener.undeclare()
        for publisher in (self._joints, self._events, *self._cameras.values()):
            publisher.undeclare()


class PolicyLink:
    """Asks ``bivla/policy/chunk`` for chunks: ``submit`` on a worker thread (realtime) or
    ``request`` blocking (lockstep)."""

    def __init__(self, session: zenoh.Session, timeout: float) -> None:
        self._session = session
        self._timeout = timeout
        self.round_trips_ms: list[float] = []
        self.failures = 0
        self._inbox: Inbox[tuple[Observation, Callable]] = Inbox(4)
        self._thread = threading.Thread(target=self._run, name="policy-link", daemon=True)
        self._thread.start()

    def submit(
        self, observation: Observation, done: Callable[[ActionChunk | None, str | None], None]
    ) -> None:
        if not self._inbox.push((observation, done)):
            done(None, "policy link queue full")

    def request(self, observation: Observation, timeout: float) -> ActionChunk:
        """One chunk for ``observation``, waiting at most ``timeout`` s.

        Raises:
            NoReplyError: no policy answered in time (the message names the key and timeout).
            BivlaError: the policy answered with an error (its text) or an undecodable reply.
        """
        start = time.perf_counter()
        try:
            chunk = request(self._session, keys.POLICY_CHUNK, observation, ActionChunk, timeout)
        except NoReplyError:
            self.failures += 1
            raise NoReplyError(
                f"no policy answered {keys.POLICY_CHUNK} within {timeout:g} s"
                " (is a policy service running?)"
            ) from None
        except BivlaError:
            self.failures += 1
            raise
        self.round_trips_ms.append((time.perf_counter() - start) * 1e3)
        return chunk

    def _run(self) -> None:
        while True:
            item = self._inbox.pop()
            if item is None:
                if self._inbox.closed:
                    return
                continue
            observation, done = item
            try:
                done(self.request(observation, self._timeout), None)
            except BivlaError as exc:
                done(None, str(exc))

    def close(self) -> None:
        self._inbox.close()
        self._thread.join(self._timeout + 0.5)


class ControlHandler:
    """Serves ``bivla/{robot}/control/*``: validates, fetches a missing embedding from the
    language service, hands the command to the loop thread and waits for its result."""

    def __init__(
        self,
        session: zenoh.Session,
        submit: Callable,
        status: Callable,
        language_timeout: float,
        command_timeout: float = 10.0,
    ) -> None:
        self._session = session
        self._submit = submit
        self._status = status
        self._language_timeout = language_timeout
        self._command_timeout = command_timeout

    def __call__(self, request_message: ControlRequest, key: str) -> ControlReply:
        name = keys.action_of_control_key(key)
        try:
            action = ControlAction(name)
        except ValueError:
            known = ", ".join(a.value for a in ControlAction)
            raise RequestError(f"unknown control action {name!r}; actions are {known}") from None
        try:
            if action is ControlAction.SET_INSTRUCTION:
                request_message = self._with_embedding(request_message)
            status = self._submit(action, request_message).result(self._command_timeout)
        except RequestError as exc:
            return ControlReply(
                ok=False,
                action=action,
                status=self._status(),
                error=fit_text(str(exc)),
                code=exc.code,
            )
        return ControlReply(ok=True, action=action, status=status)

    def _with_embedding(self, message: ControlRequest) -> ControlRequest:
        if message.embedding is not None or not message.text:
            return message
        try:
            reply = request(
                self._session,
                keys.LANGUAGE_EMBED,
                EmbedRequest(texts=[message.text]),
                EmbedReply,
                self._language_timeout,
            )
        except BivlaError as exc:
            raise RequestError(
                f"no embedding for {message.text!r}: the language service did not answer ({exc})",
                code="unavailable",
            ) from None
        return message.replace(embedding=reply.vectors[0], encoder=reply.encoder)
