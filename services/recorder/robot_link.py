"""The robot as the collector sees it, over Zenoh: control queries and episode outcomes.

Implements :class:`~services.recorder.collect.RobotClient` on ``bivla/{robot}/control/*``
(:class:`~bivla.messages.ControlRequest` -> :class:`~bivla.messages.ControlReply`) and the
``episode_ended`` events of ``bivla/{robot}/events``.
"""

from __future__ import annotations

import contextlib
import threading

import zenoh

from bivla import keys
from bivla.bus import Received, Subscription, request
from bivla.errors import DecodeError, NoReplyError, RemoteError
from bivla.messages import ControlAction, ControlReply, ControlRequest, Event, RobotStatus
from services.recorder.collect import CollectError


class RobotLink:
    """Control queries and outcome waiting for one robot (use as a context manager).

    Args:
        session: an open session. robot: robot id.
        request_timeout: how long a control query may take, s (a reset loads a scene).
    """

    def __init__(
        self, session: zenoh.Session, robot: str = keys.DEFAULT_ROBOT, request_timeout: float = 15.0
    ) -> None:
        self._session = session
        self.robot = robot
        self._timeout = request_timeout
        self._outcomes: dict[str, str | None] = {}
        self._changed = threading.Condition()
        self._events = Subscription(session, keys.events(robot), self._on_event, Event)

    def _on_event(self, received: Received) -> None:
        event = received.message
        if event.kind == "episode_ended" and event.episode:
            with self._changed:
                self._outcomes[event.episode] = (
                    None if event.outcome is None else str(event.outcome)
                )
                self._changed.notify_all()

    def control(self, action: ControlAction, message: ControlRequest) -> RobotStatus:
        """Send one control request; the robot's status after it.

        Raises:
            CollectError: the robot refused, answered with an error, or did not answer.
        """
        key = keys.control(action, self.robot)
        try:
            reply = request(self._session, key, message, ControlReply, self._timeout)
        except (RemoteError, NoReplyError, DecodeError) as exc:
            raise CollectError(f"{action.value} failed: {exc}") from None
        if not reply.ok:
            raise CollectError(f"the robot refused {action.value}: {reply.error}")
        return reply.status

    def reset(self, task: str, condition: str, seed: int) -> None:
        self.control(ControlAction.RESET, ControlRequest(task=task, condition=condition, seed=seed))

    def start_teleop(self) -> str:
        status = self.control(ControlAction.START, ControlRequest(mode="teleop"))
        if not status.episode:
            raise CollectError("the robot started no episode (its status has no episode id)")
        return status.episode

    def wait_outcome(self, episode_id: str, timeout: float) -> str | None:
        """Wait for ``episode_ended`` of ``episode_id``; on timeout stop the episode and return
        ``None``."""
        with self._changed:
            ended = self._changed.wait_for(lambda: episode_id in self._outcomes, timeout)
            if ended:
                return self._outcomes.pop(episode_id)
        # it may have ended in between; the next reset says if the robot is stuck
        with contextlib.suppress(CollectError):
            self.control(ControlAction.STOP, ControlRequest())
        return None

    def close(self) -> None:
        self._events.close()

    def __enter__(self) -> RobotLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
