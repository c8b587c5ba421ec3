"""A fake policy server (a queryable on bivla/policy/chunk in this process) answers a lockstep
robot process with every kind of bad chunk: the robot refuses each with a cause, holds, ends
the episode with that cause and goes on to the next."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator

import msgpack
import numpy as np
import pytest
from fault_helpers import Events, autonomous_episode, control, lockstep_robot, status_ok
from processes import wait_for_token

from bivla import keys
from bivla.bus import BusSettings, open_session
from bivla.codec import decode, encode
from bivla.joints import STATE_DIM
from bivla.messages import ActionChunk, ErrorReply, EventKind, Observation, Outcome, RobotMode

pytestmark = [pytest.mark.network, pytest.mark.slow]
Reply = Callable[[Observation], tuple[bytes, bool]]
"""``reply(observation) -> (payload, is_error_reply)``."""


def _chunk(observation: Observation, **fields) -> dict:
    """A valid chunk for ``observation`` as its wire map, then ``fields`` replaced there
    (bypassing the message's own checks, as a buggy peer would)."""
    still = np.tile(observation.follower.reshape(-1), (50, 1))  # hold the present pose
    good = ActionChunk(seq=observation.seq, time=observation.time, dt=0.01, actions=still,
                       model_id="fake")  # fmt: skip
    wire = msgpack.unpackb(encode(good))
    wire["data"].update(fields)
    return wire


def _array(values: np.ndarray) -> dict:
    return {"dtype": "<f8", "shape": list(values.shape), "data": values.astype("<f8").tobytes()}


def _packed(**fields) -> Reply:
    return lambda obs: (msgpack.packb(_chunk(obs, **fields), use_bin_type=True), False)


def _error(obs: Observation) -> tuple[bytes, bool]:
    return encode(ErrorReply(code="internal", message="the model exploded")), True


BAD: dict[str, tuple[Reply, str]] = {
    "off-grid dt": (_packed(dt=0.0105), "not a whole number of 1 ms control periods"),
    "absurd dt": (_packed(dt=1e9), "must be finite, > 0 and <="),
    "zero dt": (_packed(dt=0.0), "needs dt > 0"),
    "NaN values": (_packed(actions=_array(np.full((50, STATE_DIM), np.nan))), "NaN"),
    "infinite values": (_packed(actions=_array(np.full((50, STATE_DIM), np.inf))), "infinite"),
    "absurd values": (_packed(actions=_array(np.full((50, STATE_DIM), 1e9))), "at most"),
    "too many rows": (_packed(actions=_array(np.zeros((1001, STATE_DIM)))), "1001 rows"),
    "far too many rows": (_packed(actions=_array(np.zeros((100_001, STATE_DIM)))), "exceeds"),
    "wrong shape": (_packed(actions=_array(np.zeros((50, 14)))), "(50, 14)"),
    "no rows": (_packed(actions=_array(np.zeros((0, STATE_DIM)))), "at least one row"),
    "undecodable bytes": (lambda obs: (b"\x01garbage", False), "not a bivla message"),
    "truncated msgpack": (lambda obs: (_packed()(obs)[0][:40], False), "incomplete"),
    "another message type": (lambda obs: (encode(obs.overhead), False), "expected"),
    "error reply": (_error, "the model exploded"),
}


class FakePolicy:
    """Answers every chunk query with ``self.reply``; counts the queries."""

    def __init__(self, session) -> None:
        self.reply: Reply = _packed()
        self.queries = 0
        self._queryable = session.declare_queryable(keys.POLICY_CHUNK, self._on_query)

    def _on_query(self, query) -> None:
        self.queries += 1
        observation = decode(query.payload.to_bytes(), Observation)
        payload, is_error = self.reply(observation)
        if is_error:
            query.reply_err(payload)
        else:
            query.reply(keys.POLICY_CHUNK, payload)

    def close(self) -> None:
        self._queryable.undeclare()


@pytest.fixture(scope="module")
def world(router_endpoint: str, tmp_path_factory) -> Iterator[tuple[object, FakePolicy]]:
    robot = lockstep_robot(router_endpoint, tmp_path_factory.mktemp("logs") / "robot.log")
    bus = BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with open_session(bus) as session:
            wait_for_token(session, "robot", 60, robot)
            fake = FakePolicy(session)
            yield session, fake
            fake.close()
        assert robot.alive(), robot.text()
        assert robot.exit_after(signal.SIGTERM) < 2.0 and robot.process.returncode == 0
        assert "Traceback" not in robot.text(), robot.text()
    finally:
        robot.kill()


@pytest.mark.parametrize("kind", list(BAD))
def test_the_robot_refuses_a_bad_chunk_with_its_cause(world, kind: str) -> None:
    session, fake = world
    fake.reply, cause = BAD[kind]
    with Events(session) as events:
        mark = autonomous_episode(session, events)
        held = events.first(EventKind.WATCHDOG, 30, after=mark)
        ended = events.first(EventKind.EPISODE_ENDED, 30, after=mark)
    assert cause in held.reason, held.reason
    assert ended.outcome is Outcome.FAULT and cause in ended.reason, ended
    status_ok(session)


def test_a_good_chunk_after_the_bad_ones_drives_the_robot(world) -> None:
    """The same robot, after every refusal: chunks are taken again (no hold for 0.3 s)."""
    session, fake = world
    fake.reply = _packed()
    before = fake.queries  # read before the start: a lockstep robot asks at once
    with Events(session) as events:
        mark = autonomous_episode(session, events)
        # autonomous only once a chunk was taken: the follower left its hold
        events.first(EventKind.MODE_CHANGED, 10, mark, lambda e: e.mode is RobotMode.AUTONOMOUS)
        assert control(session, "stop").ok
        ended = events.first(EventKind.EPISODE_ENDED, 10, after=mark)
    assert fake.queries > before
    assert not [e for e in events.seen[mark:] if e.kind is EventKind.WATCHDOG], events.seen
    assert ended.outcome is Outcome.STOPPED, ended
