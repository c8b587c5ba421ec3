"""The robot's policy replies: a late reply to an earlier episode is dropped, and a chunk the
executor cannot use holds the follower with a watchdog event that says why (never an error on
the loop thread)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from bivla.errors import RemoteError
from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlRequest,
    EventKind,
    Outcome,
    RobotMode,
)
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings


class Outputs:
    def __init__(self) -> None:
        self.events: list = []

    def joints(self, sample) -> None:
        pass

    def frame(self, frame) -> None:
        pass

    def event(self, event) -> None:
        self.events.append(event)

    def watchdog(self) -> list[str]:
        return [e.reason for e in self.events if e.kind is EventKind.WATCHDOG]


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


def chunk_for(observation, dt: float = 0.01, rows: int = 50) -> ActionChunk:
    actions = np.tile(np.concatenate([observation.follower[0], np.zeros(10)]), (rows, 1))
    return ActionChunk(seq=observation.seq, time=observation.time, dt=dt, actions=actions,
                       model_id="held")  # fmt: skip


def answer(robot: Robot, link: HeldLink, **chunk) -> None:
    """Wait for the robot's next request, answer it with ``chunk_for(..., **chunk)``, tick."""
    tick_until(robot, lambda: link.pending)
    observation, done = link.pending.pop()
    done(chunk_for(observation, **chunk), None)
    robot.tick()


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


def test_a_chunk_the_executor_cannot_use_holds_the_follower_and_says_why() -> None:
    link, outputs = HeldLink(), Outputs()
    robot = Robot(RobotSettings(clock="realtime", max_chunk_rows=100), outputs, link)
    controller = robot.scene.controller
    try:
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        answer(robot, link)
        assert controller.mode is RobotMode.AUTONOMOUS
        answer(robot, link, dt=0.02)  # differs from the episode's: refused, not raised
        assert controller.mode is RobotMode.HOLD and robot.episode is not None
        refused = "refused the policy's chunk: chunk dt 0.02 s differs from the episode's 0.01 s"
        assert refused in outputs.watchdog()[-1]
        answer(robot, link, rows=101)  # over max_chunk_rows: a new cause, a new event
        assert "chunk of 101 rows: 1 to 100 are accepted" in outputs.watchdog()[-1]
        assert robot.watchdog_holds == 1 and len(outputs.watchdog()) == 2
        answer(robot, link)  # a good chunk again: the follower follows
        assert controller.mode is RobotMode.AUTONOMOUS
        assert robot.episode.refused == 2 and robot.episode.executor.chunks_received == 2
    finally:
        robot.close()


class OffGridLink:
    """Lockstep: answers every request with rows 12.5 ms apart (not on the 1 ms grid)."""

    def submit(self, observation, done) -> None:
        raise AssertionError("lockstep robots ask and wait")

    def request(self, observation, timeout) -> ActionChunk:
        return chunk_for(observation, dt=0.0125)


def test_a_lockstep_robot_refuses_an_off_grid_dt_and_holds() -> None:
    outputs = Outputs()
    robot = Robot(RobotSettings(clock="lockstep"), outputs, OffGridLink())
    try:
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        for _ in range(20):
            robot.tick()
        assert robot.scene.controller.mode is RobotMode.HOLD and robot.episode is not None
        (reason,) = outputs.watchdog()
        assert "chunk dt 0.0125 s is not a whole number of 1 ms control periods" in reason
    finally:
        robot.close()


def ended(outputs: Outputs):
    (event,) = [e for e in outputs.events if e.kind is EventKind.EPISODE_ENDED]
    return event


NO_POLICY = "no policy answered bivla/policy/chunk within 2 s (is a policy service running?)"


def test_a_dead_policy_is_reported_while_holding_and_in_the_timeout_reason() -> None:
    """Realtime: no chunk by 1 s (a hold), then the link's error arrives during that hold; it
    is reported too, and the timeout says why the follower held."""
    link, outputs = HeldLink(), Outputs()
    robot = Robot(RobotSettings(clock="realtime"), outputs, link)
    try:
        robot.execute(ControlAction.RESET, ControlRequest(time_limit=2.0))
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        tick_until(robot, lambda: link.pending)
        for _ in range(1100):
            robot.tick()
        assert [r.split(" (t=")[0] for r in outputs.watchdog()] == [
            "no action chunk within 1 s of the start"
        ]
        _observation, done = link.pending.pop()
        done(None, NO_POLICY)
        robot.tick()
        assert outputs.watchdog()[-1].startswith(f"the policy request failed: {NO_POLICY} (t=")
        tick_until(robot, lambda: robot.episode is None)
        assert robot.watchdog_holds == 1 and len(outputs.watchdog()) == 2  # one hold, 2 causes
    finally:
        robot.close()
    assert ended(outputs).outcome is Outcome.TIMEOUT
    assert ended(outputs).reason == (
        f"the time limit (2 s) ran out while the follower held: the policy request failed: "
        f"{NO_POLICY}"
    )


class ScriptedLink:
    """Lockstep: answers the requests in turn with ``replies`` (an exception is raised), then
    with a chunk that holds the follower where it is."""

    def __init__(self, *replies) -> None:
        self.replies = list(replies)

    def submit(self, observation, done) -> None:
        raise AssertionError("lockstep robots ask and wait")

    def request(self, observation, timeout) -> ActionChunk:
        reply = self.replies.pop(0) if self.replies else None
        if isinstance(reply, Exception):
            raise reply
        return chunk_for(observation)


def test_the_policy_error_text_is_the_hold_cause_and_the_timeout_names_it() -> None:
    oom = RemoteError("bivla/policy/chunk", "internal", "CUDA out of memory")
    outputs = Outputs()
    robot = Robot(RobotSettings(clock="lockstep"), outputs, ScriptedLink(None, oom))
    try:
        robot.execute(ControlAction.RESET, ControlRequest(time_limit=1.0))
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        while robot.episode is not None:
            robot.tick()
    finally:
        robot.close()
    cause = "the policy request failed: bivla/policy/chunk: internal: CUDA out of memory"
    (reason,) = outputs.watchdog()
    assert reason.startswith(f"{cause} (t=")
    assert ended(outputs).outcome is Outcome.TIMEOUT
    assert ended(outputs).reason == (
        f"the time limit (1 s) ran out after 1 watchdog hold; the last: {cause}"
    )
    assert ended(outputs).detail["failed_requests"] == 1


def test_a_timeout_without_holds_keeps_an_empty_reason() -> None:
    outputs = Outputs()
    robot = Robot(RobotSettings(clock="lockstep"), outputs, ScriptedLink())
    try:
        robot.execute(ControlAction.RESET, ControlRequest(time_limit=0.3))
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        while robot.episode is not None:
            robot.tick()
    finally:
        robot.close()
    assert ended(outputs).outcome is Outcome.TIMEOUT and ended(outputs).reason == ""


def lockstep_episode(link, time_limit: float, **settings) -> Outputs:
    """A lockstep autonomous episode with ``link`` run to its end; -> its outputs."""
    outputs = Outputs()
    robot = Robot(RobotSettings(clock="lockstep", **settings), outputs, link)
    try:
        robot.execute(ControlAction.RESET, ControlRequest(time_limit=time_limit))
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        while robot.episode is not None:
            robot.tick()
        assert robot.scene.controller.mode is RobotMode.HOLD  # not latched in fault
    finally:
        robot.close()
    return outputs


OOM = RemoteError("bivla/policy/chunk", "internal", "CUDA out of memory")


def test_a_hold_longer_than_hold_timeout_ends_the_episode_with_its_cause() -> None:
    """Every request fails: the follower holds from 0.1 s; past 0.4 s of that the episode ends
    (not at its 3 s time limit)."""
    outputs = lockstep_episode(ScriptedLink(None, *[OOM] * 10), 3.0, hold_timeout_s=0.4)
    end = ended(outputs)
    assert end.outcome is Outcome.FAULT
    assert end.reason == (
        "the follower held for more than 0.4 s (hold_timeout_s): the policy request failed: "
        "bivla/policy/chunk: internal: CUDA out of memory"
    )
    assert end.detail["duration"] == pytest.approx(0.1 + 0.4, abs=0.01)


def test_holds_shorter_than_hold_timeout_do_not_add_up() -> None:
    """Two holds of 0.5 s each (a failed request, a good one 0.5 s later), 0.6 s allowed."""
    link = ScriptedLink(None, OOM, None, OOM)
    outputs = lockstep_episode(link, 1.5, hold_timeout_s=0.6)
    assert ended(outputs).outcome is Outcome.TIMEOUT
    assert "after 2 watchdog holds" in ended(outputs).reason


def test_waiting_for_a_first_chunk_counts_as_a_hold() -> None:
    """Realtime, a policy that never answers: the episode ends after hold_timeout_s."""
    link, outputs = HeldLink(), Outputs()
    robot = Robot(RobotSettings(clock="realtime", hold_timeout_s=1.5), outputs, link)
    try:
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        tick_until(robot, lambda: robot.episode is None)
    finally:
        robot.close()
    assert ended(outputs).outcome is Outcome.FAULT
    assert ended(outputs).reason == (
        "the follower held for more than 1.5 s (hold_timeout_s): "
        "no action chunk within 1 s of the start"
    )
