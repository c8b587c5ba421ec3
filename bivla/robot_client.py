"""A client of the robot's control API over Zenoh: control queries and episode results.

Shared by every tool that drives the robot (``bivla collect``, ``bivla run``, evaluation): it
sends :class:`~bivla.messages.ControlRequest` to ``bivla/{robot}/control/*`` and follows
``bivla/{robot}/events`` to report each episode's phases and outcome.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass, field

from bivla import keys
from bivla.bus import Received, Subscription, request
from bivla.errors import BivlaError, DecodeError, NoReplyError, RemoteError
from bivla.messages import (
    ControlAction,
    ControlReply,
    ControlRequest,
    Event,
    EventKind,
    RobotMode,
    RobotStatus,
)

FAULT_RETRIES = 5


class RobotRefused(BivlaError):
    """The robot refused a control request, failed it, or did not answer. ``code`` is the
    refusal's kind (:class:`~bivla.messages.ControlReply` ``code``; ``None`` if no reply)."""

    def __init__(self, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class EpisodeResult:
    """What the events said about one episode.

    Attributes:
        episode: its id. outcome: ``success``, ``dropped``, ... (``None``: it never ended).
        phases: phase name -> episode time it was reached, s.
        duration: episode time at the end, s. watchdog: watchdog reasons, in order.
        detail: the episode-ended event's facts (autonomous: ``chunks``, ``chunk_rtt_median_ms``,
            ``chunk_rtt_p99_ms``, ``watchdog_holds``, ``failed_requests``).
        reason: why it ended, as the robot said (a fault's cause, ``stopped by request``, ...;
            empty for the judge's outcomes, except a timeout after watchdog holds: then why
            the follower held).
    """

    episode: str
    outcome: str | None = None
    phases: dict[str, float] = field(default_factory=dict)
    duration: float | None = None
    watchdog: list[str] = field(default_factory=list)
    detail: dict[str, str | int | float | bool] = field(default_factory=dict)
    reason: str = ""
    _start: float | None = None

    def apply(self, event: Event) -> None:
        """Fold one of this episode's events into the result."""
        if event.kind is EventKind.EPISODE_STARTED:
            self._start = event.time
        elif event.kind is EventKind.PHASE and event.phase is not None:
            self.phases[event.phase.value] = event.time - (self._start or 0.0)
        elif event.kind is EventKind.WATCHDOG:
            self.watchdog.append(event.reason)
        elif event.kind is EventKind.EPISODE_ENDED:
            self.outcome = event.outcome.value if event.outcome else "unknown"
            self.duration = float(event.detail.get("duration", 0.0))
            self.detail = dict(event.detail)
            self.reason = event.reason


class RobotClient:
    """Control queries and episode results of one robot (use as a context manager).

    Args:
        session: an open Zenoh session. robot: robot id.
        request_timeout: how long one control query may take, s (a reset loads a scene).
    """

    def __init__(
        self, session, robot: str = keys.DEFAULT_ROBOT, request_timeout: float = 15.0
    ) -> None:
        self._session = session
        self.robot = robot
        self._timeout = request_timeout
        self._results: dict[str, EpisodeResult] = {}
        self._changed = threading.Condition()
        self._events = Subscription(session, keys.events(robot), self._on_event, Event)

    def _on_event(self, received: Received) -> None:
        event: Event = received.message
        if not event.episode:
            return
        with self._changed:
            self._results.setdefault(event.episode, EpisodeResult(event.episode)).apply(event)
            self._changed.notify_all()

    def control(self, action: ControlAction, message: ControlRequest | None = None) -> RobotStatus:
        """Send one control request; return the robot's status after it.

        Raises:
            RobotRefused: the robot refused (with its reason), failed, or did not answer.
        """
        key = keys.control(action, self.robot)
        try:
            reply = request(
                self._session, key, message or ControlRequest(), ControlReply, self._timeout
            )
        except (RemoteError, NoReplyError, DecodeError) as exc:
            raise RobotRefused(f"{action.value} failed: {exc}") from None
        if not reply.ok:
            raise RobotRefused(f"the robot refused {action.value}: {reply.error}", reply.code)
        return reply.status

    def reset(
        self,
        task: str,
        condition: str,
        seed: int,
        clear_fault: bool = False,
        time_limit: float | None = None,
    ) -> RobotStatus:
        """Load a scene; with ``clear_fault``, release a latched fault first if there is one
        (an evaluation continues after an episode that ended in fault). ``time_limit``: the
        episode's limit in sim seconds (default: the task's)."""
        request = ControlRequest(task=task, condition=condition, seed=seed, time_limit=time_limit)
        for _ in range(FAULT_RETRIES):
            try:
                return self.control(ControlAction.RESET, request)
            except RobotRefused as exc:
                if not (clear_fault and exc.code == "fault"):
                    raise
            # A limit can trip again right after the release while the arm still moves fast.
            with contextlib.suppress(RobotRefused):
                self.control(ControlAction.CLEAR_FAULT)
            time.sleep(0.5)
        return self.control(ControlAction.RESET, request)

    def set_instruction(self, text: str) -> RobotStatus:
        """Set the instruction (the robot asks the language service for its embedding)."""
        return self.control(ControlAction.SET_INSTRUCTION, ControlRequest(text=text))

    def start(self, mode: RobotMode | str = RobotMode.TELEOP) -> str:
        """Start an episode; returns its id."""
        status = self.control(ControlAction.START, ControlRequest(mode=RobotMode(mode)))
        if not status.episode:
            raise RobotRefused("the robot started no episode (its status has no episode id)")
        return status.episode

    def wait(self, episode: str, timeout: float) -> EpisodeResult:
        """Wait for the end of ``episode``; on timeout stop it and return what was seen
        (``outcome`` ``None``)."""
        with self._changed:
            ended = self._changed.wait_for(
                lambda: self._results.get(episode, EpisodeResult(episode)).outcome is not None,
                timeout,
            )
            result = self._results.pop(episode, EpisodeResult(episode))
        if not ended:
            with contextlib.suppress(RobotRefused):
                self.control(ControlAction.STOP)
        return result

    def close(self) -> None:
        self._events.close()

    def __enter__(self) -> RobotClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
