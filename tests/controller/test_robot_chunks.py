"""The robot's policy replies in realtime: a late reply to an earlier episode is dropped."""

from __future__ import annotations

import time

import numpy as np

from bivla.messages import ActionChunk, ControlAction, ControlRequest, RobotMode
from services.controller.robot import Robot
from services.controller.robot_settings import RobotSettings


class Outputs:
    def joints(self, sample) -> None:
        pass

    def frame(self, frame) -> None:
        pass

    def event(self, event) -> None:
        pass


class HeldLink:
    """Keeps every submitted request's callback; answers only when told."""

    def __init__(self) -> None:
        self.pending: list = []

    def submit(self, observation, done) -> None:
        self.pending.append((observation, done))

    def request(self, observation, timeout):
        raise AssertionError("realtime robots do not block on the policy")


def tick_until(robot: Robot, condition, seconds: float = 10.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        robot.tick()
        time.sleep(0.0005)  # the in-process render thread draws the first frames


def chunk_for(observation) -> ActionChunk:
    rows = np.tile(np.concatenate([observation.follower[0], np.zeros(10)]), (50, 1))
    return ActionChunk(seq=observation.seq, time=observation.time, dt=0.01, actions=rows,
                       model_id="held")  # fmt: skip


def test_a_reply_to_the_previous_episode_does_not_drive_the_next() -> None:
    link = HeldLink()
    robot = Robot(RobotSettings(clock="realtime"), Outputs(), link)
    start = ControlRequest(mode=RobotMode.AUTONOMOUS)
    try:
        robot.execute(ControlAction.START, start)
        tick_until(robot, lambda: link.pending)
        first_observation, first_done = link.pending.pop()
        robot.execute(ControlAction.STOP, ControlRequest())
        robot.execute(ControlAction.RESET, ControlRequest(seed=1))
        robot.execute(ControlAction.START, start)
        second = robot.episode
        tick_until(robot, lambda: link.pending)
        first_done(chunk_for(first_observation), None)  # arrives during the second episode
        for _ in range(5):
            robot.tick()
        assert second.executor.chunks_received == 0
        observation, done = link.pending.pop()
        done(chunk_for(observation), None)
        robot.tick()
        assert second.executor.chunks_received == 1
    finally:
        robot.close()
