"""The policy process stopped (SIGSTOP, then SIGCONT) and killed (SIGKILL) in the middle of a
lockstep robot's autonomous episode: the robot holds with a cause, the episode ends with a
reason, nothing crashes, and the robot goes on serving."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
from fault_helpers import Events, autonomous_episode, control, lockstep_robot, status_ok
from processes import ServiceProcess, client_env, wait_for_token

from bivla.bus import BusSettings, open_session
from bivla.messages import EventKind, Outcome

pytestmark = [pytest.mark.network, pytest.mark.slow]
DEMO = "scripted:two-target:down:2"


@pytest.fixture(scope="module")
def world(router_endpoint: str, tmp_path_factory) -> Iterator[tuple[ServiceProcess, object]]:
    """A lockstep robot and a replaying policy (the policy's own start takes ~10 s)."""
    logs: Path = tmp_path_factory.mktemp("logs")
    robot = lockstep_robot(router_endpoint, logs / "robot.log")
    policy = ServiceProcess(
        "bivla.cli.main", ["replay-policy", DEMO], client_env(router_endpoint), logs / "policy.log"
    )
    bus = BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with open_session(bus) as session:
            wait_for_token(session, "robot", 60, robot)
            wait_for_token(session, "policy", 120, policy)
            yield policy, session
        assert robot.alive(), robot.text()
        assert robot.exit_after(signal.SIGTERM) < 2.0 and robot.process.returncode == 0
        assert "Traceback" not in robot.text(), robot.text()
    finally:
        policy.kill()
        robot.kill()


def _held_then_ended(events: Events, mark: int) -> tuple[str, str]:
    """The first watchdog's reason and the end's reason of the episode started at ``mark``."""
    dog = events.first(EventKind.WATCHDOG, 30, after=mark)
    ended = events.first(EventKind.EPISODE_ENDED, 30, after=mark)
    assert ended.outcome is Outcome.FAULT, ended
    return dog.reason, ended.reason


def _mid_episode(events: Events, mark: int) -> None:
    """Wait until the policy drives the episode: the first task phase is reached."""
    events.first(EventKind.PHASE, 60, after=mark)


def test_a_stopped_policy_holds_the_robot_then_a_resumed_one_drives_again(world) -> None:
    policy, session = world
    with Events(session) as events:
        mark = autonomous_episode(session, events)
        _mid_episode(events, mark)
        policy.process.send_signal(signal.SIGSTOP)
        try:
            held, reason = _held_then_ended(events, mark)
        finally:
            policy.process.send_signal(signal.SIGCONT)
        assert "no policy answered" in held, held
        assert "held" in reason and "no policy answered" in reason, reason
        status_ok(session)
        again = autonomous_episode(session, events)  # the resumed policy answers again
        _mid_episode(events, again)
        assert not [e for e in events.seen[again:] if e.kind is EventKind.WATCHDOG]
        assert control(session, "stop").ok
    assert policy.alive()


def test_a_killed_policy_holds_the_robot_and_ends_the_episode(world) -> None:
    policy, session = world
    with Events(session) as events:
        mark = autonomous_episode(session, events)
        _mid_episode(events, mark)
        policy.process.send_signal(signal.SIGKILL)
        policy.wait()
        held, reason = _held_then_ended(events, mark)
        assert "no policy answered" in held, held
        assert "held" in reason and "no policy answered" in reason, reason
        status_ok(session)
