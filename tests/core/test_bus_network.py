"""The bus helpers over a real Zenoh network on loopback (embedded router + client sessions)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import threading
import time

import msgpack
import numpy as np
import pytest

from bivla import keys
from bivla.bus import (
    BusSettings,
    Presence,
    RequestError,
    Service,
    Subscription,
    open_session,
    request,
)
from bivla.codec import decode, encode
from bivla.errors import BusError, NoReplyError, RemoteError
from bivla.messages import (
    EmbedReply,
    EmbedRequest,
    Empty,
    ErrorReply,
    Event,
    Frame,
    Heartbeat,
    Instruction,
    JointSample,
    Observation,
)

pytestmark = pytest.mark.network


def joint_sample(seq: int) -> JointSample:
    return JointSample(
        time=seq * 1e-3,
        seq=seq,
        mode="hold",
        leader=np.zeros((3, 5)),
        follower=np.full((3, 5), seq, float),
    )


def wait_until(predicate, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def test_malformed_messages_are_counted_and_skipped(bus: BusSettings) -> None:
    got: list[int] = []
    with open_session(bus) as pub_session, open_session(bus) as sub_session:
        with Subscription(
            sub_session, keys.joints(), lambda r: got.append(r.message.seq), JointSample
        ) as sub:
            publisher = pub_session.declare_publisher(keys.joints())
            time.sleep(0.2)  # let the subscription propagate through the router
            for seq in range(20):
                publisher.put(encode(joint_sample(seq)))
                if seq % 5 == 0:
                    publisher.put(b"\xc1 not msgpack")
                    publisher.put(encode(Instruction(id="x", text="t", robot="r", wall_time=0)))
            assert wait_until(lambda: len(got) == 20)
            assert got == list(range(20))
            assert wait_until(lambda: sub.stats.malformed == 8)
            assert sub.stats.delivered == 20 and sub.stats.dropped == 0
            publisher.undeclare()


def test_a_handler_error_does_not_stop_the_stream(bus: BusSettings) -> None:
    got: list[int] = []

    def handler(received) -> None:
        if received.message.seq == 1:
            raise RuntimeError("boom")
        got.append(received.message.seq)

    with open_session(bus) as a, open_session(bus) as b:
        with Subscription(b, keys.joints("r9"), handler, JointSample) as sub:
            time.sleep(0.2)
            for seq in range(3):
                a.put(keys.joints("r9"), encode(joint_sample(seq)))
            assert wait_until(lambda: got == [0, 2])
            assert sub.stats.failed == 1


def embed(request_message: EmbedRequest, key: str) -> EmbedReply:
    if "forbidden" in request_message.texts:
        raise RequestError("the word 'forbidden' is not allowed", code="bad_request")
    if "crash" in request_message.texts:
        raise ZeroDivisionError("division by zero")
    vectors = np.stack([np.full(4, len(t), np.float32) for t in request_message.texts])
    return EmbedReply(vectors=vectors, encoder="test", dim=4)


def test_a_queryable_answers_and_refuses_with_reasons(bus: BusSettings) -> None:
    with open_session(bus) as server, open_session(bus) as client:
        with Service(server, keys.LANGUAGE_EMBED, EmbedRequest, embed) as service:
            time.sleep(0.2)
            reply = request(
                client, keys.LANGUAGE_EMBED, EmbedRequest(texts=["ab", "abc"]), EmbedReply
            )
            assert reply.vectors[:, 0].tolist() == [2.0, 3.0]
            with pytest.raises(RemoteError, match="bad_request: the word 'forbidden'"):
                request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=["forbidden"]), EmbedReply)
            with pytest.raises(RemoteError, match="internal: ZeroDivisionError"):
                request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=["crash"]), EmbedReply)
            with pytest.raises(RemoteError, match="bad_request: expected a 'embed_request'"):
                request(
                    client,
                    keys.LANGUAGE_EMBED,
                    Instruction(id="1", text="t", robot="r", wall_time=0),
                    EmbedReply,
                )
            # still serving after every kind of bad request
            ok = request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=["a"]), EmbedReply)
            assert ok.vectors.shape == (1, 4)
            assert service.stats.delivered == 2 and service.stats.failed == 1


def test_a_query_nobody_serves_times_out_clearly(bus: BusSettings) -> None:
    with open_session(bus) as client, pytest.raises(NoReplyError, match="is its service running"):
        request(client, keys.POLICY_CHUNK, None, EmbedReply, timeout=0.3)


def test_a_queryable_that_does_not_answer_in_time_is_no_reply_not_a_remote_error(
    bus: BusSettings,
) -> None:
    """A hung server (stopped, deadlocked) keeps its queryable: Zenoh itself then answers the
    query with a timeout error, which must read as "no reply", not as the server's refusal."""
    held = []
    with open_session(bus) as server, open_session(bus) as client:
        queryable = server.declare_queryable("bivla/test/hung", held.append)
        time.sleep(0.3)
        try:
            with pytest.raises(NoReplyError, match=r"no reply from bivla/test/hung within 0\.5 s"):
                request(client, "bivla/test/hung", None, Empty, timeout=0.5)
        finally:
            held.clear()
            queryable.undeclare()


def test_liveliness_token_appears_and_disappears_with_its_session(bus: BusSettings) -> None:
    changes: list[tuple[str, str]] = []
    with open_session(bus) as watcher:
        listener = watcher.liveliness().declare_subscriber(
            keys.ALIVE_ALL, lambda s: changes.append((str(s.key_expr), str(s.kind)))
        )
        with open_session(bus) as service_session:
            presence = Presence(service_session, "policy", instance="replica1")
            assert wait_until(lambda: ("bivla/alive/policy/replica1", "SampleKind.PUT") in changes)

            # A liveliness query right after the PUT can still miss the token under load (seen
            # 2 in 9 full runs here): what a user's `bivla alive` sees within a moment is asserted.
            def alive() -> list[str]:
                return [str(r.ok.key_expr) for r in watcher.liveliness().get(keys.ALIVE_ALL)]

            assert wait_until(lambda: alive() == ["bivla/alive/policy/replica1"])
        # the session closed without undeclaring the token: the router drops it
        assert presence.instance == "replica1"
        assert wait_until(lambda: ("bivla/alive/policy/replica1", "SampleKind.DELETE") in changes)
        listener.undeclare()


def test_heartbeat_reports_a_stalled_main_loop(bus: BusSettings) -> None:
    beats: list[Heartbeat] = []
    with open_session(bus) as a, open_session(bus) as b:
        with Subscription(b, keys.HEARTBEAT_ALL, lambda r: beats.append(r.message), Heartbeat):
            time.sleep(0.2)
            with Presence(a, "robot", period=0.05) as presence:
                assert wait_until(lambda: len(beats) >= 2)
                presence.beat("episode")
                time.sleep(0.4)  # the main loop "hangs": no beat() for 0.4 s
                assert wait_until(lambda: beats[-1].stalled_s > 0.3)
            assert {beat.service for beat in beats} == {"robot"}
            assert "episode" in {beat.state for beat in beats}


def test_a_client_without_router_fails_with_a_hint() -> None:
    settings = BusSettings(connect=["tcp/127.0.0.1:1"], connect_timeout_ms=200)
    with pytest.raises(BusError, match="bivla router"), open_session(settings):
        pass


def test_a_router_on_a_taken_port_says_what_to_do(router_endpoint: str) -> None:
    settings = BusSettings(mode="router", listen=[router_endpoint])  # the fixture's router
    with pytest.raises(BusError, match="is taken: is another router") as caught:
        with open_session(settings):
            pass
    assert router_endpoint in str(caught.value) and "--port" in str(caught.value)


def _run_echo(bus_env: dict[str, str], *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", "echo", "bivla/**", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=bus_env,
    )


def test_bivla_echo_prints_what_another_process_publishes(bus, bus_env) -> None:
    echo = _run_echo(bus_env, "--json", "--count", "6", "--timeout", "30")
    with open_session(bus) as session:
        seq = 0
        while echo.poll() is None and seq < 600:
            session.put(keys.joints(), encode(joint_sample(seq)))
            session.put(keys.events(), b"\x00garbage")
            seq += 1
            time.sleep(0.05)
    out, err = echo.communicate(timeout=10)
    assert echo.returncode == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) == 6
    samples = [line for line in lines if line["type"] == "joint_sample"]
    broken = [line for line in lines if line["type"] is None]
    assert samples and broken
    assert samples[0]["key"] == "bivla/omx0/joints"
    assert len(samples[0]["data"]["follower"]["values"]) == 15
    assert "undecodable" in broken[0]["data"]


def test_bivla_echo_stops_on_sigint(bus, bus_env) -> None:
    echo = _run_echo(bus_env)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(echo.stdout), daemon=True)
    reader.start()
    with open_session(bus) as session:  # publish until echo is surely subscribed
        deadline = time.monotonic() + 60
        while not lines and time.monotonic() < deadline:
            session.put(keys.joints(), encode(joint_sample(0)))
            time.sleep(0.05)
    assert lines, "bivla echo printed nothing"
    echo.send_signal(2)
    start = time.monotonic()
    echo.wait(timeout=10)
    assert echo.returncode == 0
    assert time.monotonic() - start < 2.0


def test_the_process_exits_promptly_after_using_the_bus(bus_env) -> None:
    script = textwrap.dedent(
        """
        import numpy as np
        from bivla import keys
        from bivla.bus import BusSettings, Presence, Service, Subscription, open_session, request
        from bivla.messages import EmbedReply, EmbedRequest
        from bivla.settings import load_settings

        settings = load_settings(BusSettings)
        def reply(req, key):
            return EmbedReply(vectors=np.zeros((1, 2), np.float32), encoder="x", dim=2)

        with open_session(settings) as s:
            with Presence(s, "exit-test"), Subscription(s, "bivla/**", lambda r: None), \\
                    Service(s, "bivla/exit-test/q", EmbedRequest, reply):
                request(s, "bivla/exit-test/q", EmbedRequest(texts=["a"]), EmbedReply)
        print("closed")
        """
    )
    start = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-c", script], env=bus_env, capture_output=True, text=True, timeout=30
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "closed"
    assert time.monotonic() - start < 10.0


def test_events_round_trip_over_the_network(bus: BusSettings) -> None:
    got: list[Event] = []
    event = Event(time=1.0, wall_time=time.time(), robot="omx0", kind="phase", phase="move")
    with open_session(bus) as a, open_session(bus) as b:
        done = threading.Event()
        with Subscription(b, keys.events(), lambda r: (got.append(r.message), done.set())):
            time.sleep(0.2)
            a.put(keys.events(), encode(event))
            assert done.wait(5)
    assert got == [event]
    assert decode(encode(got[0]), Event).phase == "move"


def test_a_state_of_1e300_is_a_bad_request_not_an_internal_error(bus: BusSettings) -> None:
    """An observation whose follower state holds 1e300 (finite, but any arithmetic on it
    overflows) is refused at decode with the field named; the handler never sees it."""
    frame = Frame(time=0, seq=0, camera="overhead", encoding="jpeg", width=4, height=2, data=b"")
    good = Observation(robot="omx0", episode="e", seq=1, time=0.0, follower=np.zeros((3, 5)),
                       overhead=frame, gripper=frame.replace(camera="gripper"))  # fmt: skip
    wire = msgpack.unpackb(encode(good))
    wire["data"]["follower"]["data"] = np.full(15, 1e300, "<f8").tobytes()
    seen: list = []
    with open_session(bus) as server, open_session(bus) as client:
        with Service(server, "bivla/test/policy", Observation, seen.append) as service:
            time.sleep(0.2)
            replies = list(client.get("bivla/test/policy", payload=msgpack.packb(wire), timeout=5))
    (reply,) = replies
    error = decode(reply.err.payload.to_bytes(), ErrorReply)
    assert error.code == "bad_request", error
    assert "Observation.follower: values must be at most 1e+06 in magnitude" in error.message
    assert seen == [] and service.stats.malformed == 1 and service.stats.failed == 0
