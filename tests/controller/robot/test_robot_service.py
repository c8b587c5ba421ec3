"""The robot service over a real loopback Zenoh network (robot and policy as subprocesses)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import numpy as np
import pytest

from bivla import keys
from bivla.bus import BusSettings, Subscription, open_session, request
from bivla.messages import (
    ControlReply,
    ControlRequest,
    Event,
    EventKind,
    Frame,
    JointSample,
    Outcome,
    RobotMode,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]
HELD_S = 2.0
"""Sim time (s) the watchdog test watches the follower hold before it stops the episode."""


def wait_for_token(session, service: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        replies = list(session.liveliness().get(f"bivla/alive/{service}/**", timeout=1.0))
        if any(r.ok is not None for r in replies):
            return
        time.sleep(0.2)
    raise TimeoutError(f"no {service} token within {timeout} s")


def start(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(process: subprocess.Popen, timeout: float = 5.0) -> float:
    """SIGINT, wait, return how long the exit took (s)."""
    begin = time.monotonic()
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return time.monotonic() - begin


@pytest.fixture(scope="module")
def robot(router_endpoint: str) -> Iterator[subprocess.Popen]:
    env = _env(router_endpoint)
    process = start(["robot", "--clock", "lockstep"], env)
    settings = BusSettings(connect=[router_endpoint])
    with open_session(settings) as session:
        wait_for_token(session, "robot")
    yield process
    took = stop(process)
    assert process.returncode == 0, process.stderr.read()
    assert took < 2.0, f"robot took {took:.2f} s to exit after SIGINT"


def _env(endpoint: str) -> dict[str, str]:
    import os

    env = dict(os.environ)
    env.update({"BIVLA_ZENOH_CONNECT": endpoint, "BIVLA_ZENOH_MODE": "client"})
    return env


def control(session, action: str, **fields) -> ControlReply:
    return request(
        session, keys.control(action), ControlRequest(**fields), ControlReply, timeout=15.0
    )


class Watch:
    """Collects the robot's events, joint samples and frames."""

    def __init__(self, session) -> None:
        self.events: list[Event] = []
        self.samples: list[JointSample] = []
        self.frames: dict[str, list[Frame]] = {"overhead": [], "gripper": []}
        self._subs = [
            Subscription(session, keys.events(), lambda r: self.events.append(r.message), Event),
            Subscription(
                session,
                keys.joints(),
                lambda r: self.samples.append(r.message),
                JointSample,
                capacity=200_000,
            ),
            Subscription(
                session,
                "bivla/omx0/camera/*",
                lambda r: self.frames[r.message.camera].append(r.message),
                Frame,
            ),
        ]
        time.sleep(0.3)

    @property
    def joint_stats(self):
        return self._subs[1].stats

    def ended(self, timeout: float = 120.0) -> Event:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            done = [e for e in self.events if e.kind is EventKind.EPISODE_ENDED]
            if done:
                time.sleep(0.3)  # let the tail of the streams arrive
                return done[-1]
            time.sleep(0.05)
        raise TimeoutError("no episode_ended event")

    def first(self, kind: EventKind, timeout: float) -> Event:
        """The first event of ``kind`` (waits up to ``timeout`` s for it)."""
        deadline = time.monotonic() + timeout
        while not (found := [e for e in self.events if e.kind is kind]):
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {kind.value} event within {timeout} s")
            time.sleep(0.02)
        return found[0]

    def close(self) -> None:
        for sub in self._subs:
            sub.close()


def test_teleop_episode_over_zenoh_streams_every_sample(robot, bus) -> None:
    with open_session(bus) as session:
        watch = Watch(session)
        assert control(session, "reset", task="two-target", condition="up", seed=4).ok
        reply = control(session, "start", mode="teleop")
        assert reply.ok, reply.error
        ended = watch.ended()
        watch.close()
    assert ended.outcome is Outcome.SUCCESS
    assert ended.detail["ball_in"] == "up"  # where the ball ended, in the task's words
    episode = ended.episode
    samples = [s for s in watch.samples if s.episode == episode]
    seqs = np.array([s.seq for s in samples])
    assert watch.joint_stats.dropped == 0, "this test's own subscriber fell behind"
    assert len(seqs) > 5000 and np.all(np.diff(seqs) == 1), "joint samples were lost"
    duration = samples[-1].time - samples[0].time
    for camera, frames in watch.frames.items():
        mine = [f for f in frames if f.episode == episode]
        assert abs(len(mine) - duration * 100) <= 2, f"{camera}: {len(mine)} frames"
        gaps = np.diff([f.time for f in mine])
        np.testing.assert_allclose(gaps, 0.01, atol=1e-6)
    phases = [e.phase for e in watch.events if e.kind is EventKind.PHASE]
    assert phases == ["pick", "move", "place"]


def test_bad_requests_get_reasons_and_change_nothing(robot, bus) -> None:
    with open_session(bus) as session:
        before = control(session, "reset", task="two-source", condition="down", seed=1).status
        cases = [
            ("reset", {"task": "juggling"}, "unknown task"),
            ("reset", {"condition": "sideways"}, "condition"),
            ("reset", {"seed": -3}, "seed"),
            ("reset", {"time_limit": 0.0}, "time_limit"),
            ("start", {"mode": "hold"}, "teleop or autonomous"),
            ("clear_fault", {}, "not in fault"),
            ("stop", {}, "no episode"),
            ("set_instruction", {"text": ""}, "non-empty"),
        ]
        for action, fields, words in cases:
            reply = control(session, action, **fields)
            assert not reply.ok and words in reply.error, (action, reply.error)
            assert reply.status.task == before.task and reply.status.seed == before.seed
            assert reply.status.mode is RobotMode.HOLD


def test_a_reset_time_limit_ends_the_episode_in_timeout(robot, bus) -> None:
    with open_session(bus) as session:
        watch = Watch(session)
        try:
            reset = control(session, "reset", task="two-target", condition="up", seed=2,
                            time_limit=0.5)  # fmt: skip
            assert reset.ok, reset.error
            assert control(session, "start", mode="teleop").ok
            ended = watch.ended(60.0)
        finally:
            watch.close()
    assert ended.outcome is Outcome.TIMEOUT
    assert ended.detail["duration"] == pytest.approx(0.5, abs=0.02)


def test_estop_latches_until_clear_fault(robot, bus) -> None:
    with open_session(bus) as session:
        assert control(session, "reset", task="two-target", condition="up", seed=0).ok
        assert control(session, "estop").status.mode is RobotMode.FAULT
        refused = control(session, "start", mode="teleop")
        assert not refused.ok and "fault" in refused.error
        assert not control(session, "reset").ok
        assert control(session, "status").status.mode is RobotMode.FAULT
        cleared = control(session, "clear_fault")
        assert cleared.ok and cleared.status.mode is RobotMode.HOLD
        assert control(session, "reset").ok


def test_autonomous_replay_of_the_same_seed_succeeds(robot, bus, router_endpoint) -> None:
    policy = start(["replay-policy", "scripted:two-source:up:5"], _env(router_endpoint))
    try:
        with open_session(bus) as session:
            wait_for_token(session, "policy", timeout=120)
            watch = Watch(session)
            assert control(session, "reset", task="two-source", condition="up", seed=5).ok
            reply = control(session, "start", mode="autonomous")
            assert reply.ok, reply.error
            ended = watch.ended()
            watch.close()
        assert ended.outcome is Outcome.SUCCESS, ended
        # the episode's chunk figures: about one chunk per requery period, real round trips
        assert ended.detail["chunks"] >= ended.detail["duration"] / 0.5
        assert 0 < ended.detail["chunk_rtt_median_ms"] <= ended.detail["chunk_rtt_p99_ms"]
        assert ended.detail["watchdog_holds"] == 0 and ended.detail["failed_requests"] == 0
    finally:
        stop(policy)


def test_watchdog_holds_the_follower_when_the_policy_dies(robot, bus, router_endpoint) -> None:
    policy = start(["replay-policy", "scripted:two-target:down:2"], _env(router_endpoint))
    try:
        with open_session(bus) as session:
            wait_for_token(session, "policy", timeout=120)
            watch = Watch(session)
            assert control(session, "reset", task="two-target", condition="down", seed=2).ok
            assert control(session, "start", mode="autonomous").ok
            deadline = time.monotonic() + 60
            while not any(e.phase == "pick" for e in watch.events):
                assert time.monotonic() < deadline, "never reached pick"
                time.sleep(0.02)
            policy.kill()
            policy.wait()
            dog = watch.first(EventKind.WATCHDOG, timeout=30)
            # Watch HELD_S of sim time in hold, then stop (the task's own time limit is
            # tens of seconds away and would only repeat the same check).
            while not [s for s in watch.samples if s.time > dog.time + HELD_S]:
                assert time.monotonic() < deadline + 60, "the held episode stopped advancing"
                time.sleep(0.05)
            assert control(session, "stop").ok
            ended = watch.ended()
            watch.close()
    finally:
        stop(policy)
    story = [(e.kind.value, e.phase, e.outcome, e.reason) for e in watch.events]
    assert "holding the follower" in dog.reason, story
    held = [s for s in watch.samples if s.episode == ended.episode and s.time > dog.time]
    assert held[-1].time - held[0].time > HELD_S - 0.01
    assert all(s.mode is RobotMode.HOLD for s in held[5:]), story
    angles = np.stack([s.follower[0, :4] for s in held])
    drift = np.abs(angles - angles[0]).max()
    assert drift < 0.05, f"follower moved {drift:.3f} rad in {HELD_S} s of holding"
    assert ended.outcome is Outcome.STOPPED, story
