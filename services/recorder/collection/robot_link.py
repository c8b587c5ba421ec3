"""The robot as the collector sees it: :class:`bivla.robot_client.RobotClient` with the
collector's error type and its :class:`~services.recorder.collection.collect.RobotClient`
protocol."""

from __future__ import annotations

from bivla.messages import ControlAction, ControlRequest, RobotStatus
from bivla.robot_client import RobotClient, RobotRefused
from services.recorder.collection.collect import CollectError


class RobotLink(RobotClient):
    """Control queries and outcome waiting for one robot, raising :class:`CollectError`."""

    def control(self, action: ControlAction, message: ControlRequest | None = None) -> RobotStatus:
        try:
            return super().control(action, message)
        except RobotRefused as exc:
            raise CollectError(str(exc)) from None

    def start_teleop(self) -> str:
        try:
            return self.start("teleop")
        except RobotRefused as exc:
            raise CollectError(str(exc)) from None

    def wait_outcome(self, episode_id: str, timeout: float) -> str | None:
        """The outcome of ``episode_id``, or ``None`` if it did not end within ``timeout`` s
        (it is stopped then)."""
        return self.wait(episode_id, timeout).outcome
