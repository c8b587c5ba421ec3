"""Every service as a real process (lockstep robot, policy server, language, recorder,
gateway) fed bad input: a corpus of malformed payloads on every queryable and subscribed key
of ``bivla topics``, bad HTTP requests, and a schemathesis run against the live gateway. Every
malformed query gets an error reply, nothing crashes, and every service answers a valid
request afterwards."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import msgpack
import numpy as np
import pytest
import schemathesis
from fault_helpers import control, lockstep_robot, status_ok
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from processes import ServiceProcess, client_env, wait_for_token
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.errors import FailureGroup
from schemathesis.specs.openapi.checks import response_schema_conformance

from bivla import keys
from bivla.bus import BusSettings, open_session, request
from bivla.codec import decode, encode
from bivla.messages import (
    ActionChunk,
    ControlAction,
    EmbedReply,
    EmbedRequest,
    Empty,
    EpisodeList,
    ErrorReply,
    RecorderStatus,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]
TESTS = Path(__file__).resolve().parents[1]
SERVICES = ("robot", "policy", "language", "recorder", "gateway")
STREAMS = r"^/(events|cameras/\{name\}/stream)$"


@dataclass
class World:
    session: object
    url: str
    processes: dict[str, ServiceProcess]


def _policy_helpers():
    sys.path.insert(0, str(TESTS / "policy"))
    import policy_helpers

    return policy_helpers


def _start(endpoint: str, folder: Path, checkpoint: Path, port: int) -> dict[str, ServiceProcess]:
    env = client_env(endpoint)
    return {
        "robot": lockstep_robot(endpoint, folder / "robot.log"),
        "policy": ServiceProcess(
            "services.policy", ["--checkpoint", str(checkpoint), "--runtime", "torch"], env,
            folder / "policy.log",
        ),
        "language": ServiceProcess("services.language", [], env, folder / "language.log"),
        "recorder": ServiceProcess(
            "services.recorder", [], dict(env, BIVLA_RECORDER_ROOT=str(folder / "rec")),
            folder / "recorder.log",
        ),
        "gateway": ServiceProcess(
            "services.gateway", [], dict(env, BIVLA_GATEWAY_PORT=str(port)),
            folder / "gateway.log",
        ),
    }  # fmt: skip


@pytest.fixture(scope="module")
def world(router_endpoint: str, tmp_path_factory) -> Iterator[World]:
    sys.path.insert(0, str(TESTS / "gateway"))
    from gw_helpers import free_tcp_port

    folder = tmp_path_factory.mktemp("world")
    checkpoint = _policy_helpers().trained_tiny_checkpoint(folder / "tiny")
    port = free_tcp_port()
    processes = _start(router_endpoint, folder, checkpoint, port)
    bus = BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with open_session(bus) as session:
            for name, process in processes.items():
                wait_for_token(session, name, 120, process)
            yield World(session, f"http://127.0.0.1:{port}", processes)
        for name, process in processes.items():
            assert process.alive(), f"{name} died:\n{process.text()}"
            took = process.exit_after(signal.SIGTERM)
            assert process.process.returncode == 0 and took < 2.0, f"{name}: {process.text()}"
            assert "Traceback" not in process.text(), f"{name}:\n{process.text()}"
    finally:
        for process in processes.values():
            process.kill()


# -- the corpus ---------------------------------------------------------------------------


def _array(shape: list[int], data: bytes = b"") -> dict:
    return {"dtype": "<f8", "shape": shape, "data": data}


def corpus() -> dict[str, bytes]:
    """Malformed payloads by name: none decodes as any message a service expects."""
    rng = np.random.default_rng(27)
    envelope = {"v": 1, "type": "observation", "data": {}}
    truncated = encode(_policy_helpers().observation(None, None))
    wrong_types = {"seq": "seven", "time": [1.0], "robot": 5, "follower": {"a": 1},
                   "texts": 3, "episode": b"\xff", "mode": 12}  # fmt: skip
    return {
        "random bytes": rng.bytes(64),
        "random kilobytes": rng.bytes(64 * 1024),
        "not msgpack": b"\xc1" * 16,
        "truncated msgpack": truncated[: len(truncated) // 2],
        "msgpack list": msgpack.packb([1, 2, 3]),
        "no envelope": msgpack.packb({"hello": "world"}),
        "future schema": msgpack.packb({"v": 99, "type": "observation", "data": {}}),
        "unknown type": msgpack.packb({"v": 1, "type": "no_such_message", "data": {}}),
        "empty data": msgpack.packb(envelope),
        "wrong field types": msgpack.packb(
            {"v": 1, "type": "control_request", "data": wrong_types}
        ),
        "wrong types, every kind": msgpack.packb(
            {"v": 1, "type": "embed_request", "data": {"texts": [1, None, {"x": 2}]}}
        ),
        "huge declared array": msgpack.packb(
            {**envelope, "data": {"follower": _array([10**12, 15])}}, use_bin_type=True
        ),
        "huge payload": msgpack.packb(
            {"v": 1, "type": "frame", "data": {"data": bytes(4 << 20)}}, use_bin_type=True
        ),
        "deep nesting": b"\x91" * 10_000 + b"\x00",
        "another message": encode(ErrorReply(code="x", message="not a request")),
    }


def _targets() -> tuple[list[str], list[str]]:
    """Every concrete queryable and subscribed key of ``bivla topics``."""
    fill = {"robot": keys.DEFAULT_ROBOT, "service": "robot/fuzz"}
    queryables, subscribed = [], []
    for spec in keys.TOPICS:
        if spec.kind is keys.KeyKind.LIVELINESS:
            continue
        names = [{"camera": c} for c in keys.CAMERAS] if "{camera}" in spec.template else [{}]
        if "{action}" in spec.template:
            names = [{"action": a.value} for a in ControlAction]
        for extra in names:
            key = spec.template.format(**fill, **extra)
            (queryables if spec.kind is keys.KeyKind.QUERYABLE else subscribed).append(key)
    return queryables, subscribed


def test_the_targets_cover_every_service_s_inputs() -> None:
    queryables, subscribed = _targets()
    assert {keys.POLICY_CHUNK, keys.LANGUAGE_EMBED, keys.RECORDER_STATUS,
            keys.RECORDER_EPISODES, keys.control("estop")} <= set(queryables)  # fmt: skip
    assert {keys.joints(), keys.events(), keys.INSTRUCTION,
            keys.camera("overhead")} <= set(subscribed)  # fmt: skip


def test_malformed_payloads_get_error_replies_and_break_nothing(world: World) -> None:
    queryables, subscribed = _targets()
    payloads = corpus()
    for key in subscribed:
        for payload in payloads.values():
            world.session.put(key, payload)
    unanswered = []
    for key in queryables:
        for name, payload in payloads.items():
            replies = list(world.session.get(key, payload=payload, timeout=5))
            codes = [decode(r.err.payload.to_bytes(), ErrorReply).code for r in replies
                     if r.err is not None]  # fmt: skip
            if len(replies) != 1 or codes != ["bad_request"]:
                unanswered.append((key, name, len(replies), codes))
    assert not unanswered, unanswered
    _every_service_answers(world)


def _every_service_answers(world: World) -> None:
    session = world.session
    status_ok(session)
    helpers = _policy_helpers()
    good = helpers.observation(helpers.fake_embeddings(["put ball upward"])["put ball upward"],
                               "fake")  # fmt: skip
    assert request(session, keys.POLICY_CHUNK, good, ActionChunk, timeout=10).actions.shape[1] == 15
    embed = EmbedRequest(texts=["put ball up"])
    assert request(session, keys.LANGUAGE_EMBED, embed, EmbedReply, timeout=10).vectors.shape[0]
    assert request(session, keys.RECORDER_STATUS, Empty(), RecorderStatus, timeout=5).root
    request(session, keys.RECORDER_EPISODES, Empty(), EpisodeList, timeout=5)
    health = httpx.get(f"{world.url}/health", timeout=5)
    assert health.status_code == 200 and health.json()["zenoh"], health.text
    for name, process in world.processes.items():
        assert process.alive(), f"{name} died:\n{process.text()}"


# -- the gateway ----------------------------------------------------------------------------


def _raw(body: bytes, content_type: str = "application/json") -> dict:
    return {"content": body, "headers": {"content-type": content_type}}


BAD_HTTP = [
    ("POST", "/instructions", _raw(b'{"text": "put ball')),
    ("POST", "/instructions", _raw(b"\xff\xfe\x00bad utf-8")),
    ("POST", "/instructions", _raw(b"[" * 50_000 + b"]" * 50_000)),
    ("POST", "/instructions", {"json": {"text": "x" * 1_000_000}}),
    ("POST", "/instructions", _raw(b"text=hi", "application/x-www-form-urlencoded")),
    ("POST", "/episodes", _raw(b'{"task": "two-target", "seed": NaN}')),
    ("POST", "/episodes", {"json": {"task": ["a"], "condition": {"x": 1}, "seed": -1}}),
    ("POST", "/episodes", {"json": {"task": "two-target", "seed": 10**40}}),
    ("POST", "/estop", _raw(bytes(8 << 20))),
    ("GET", "/status", {"params": {"robot": "../../etc/passwd"}}),
    ("GET", "/status", {"params": {"robot": "x" * 10_000}}),
    ("GET", "/cameras/nope.jpg", {}),
    ("GET", "/cameras/overhead.jpg", {"params": {"robot": "*"}}),
    ("GET", "/episodes/../../etc/passwd", {}),
    ("DELETE", "/estop", {}),
    ("PATCH", "/episodes", {"json": {}}),
]


@pytest.mark.parametrize(("method", "path", "extra"), BAD_HTTP, ids=range(len(BAD_HTTP)))
def test_bad_http_requests_are_4xx(world: World, method: str, path: str, extra: dict) -> None:
    response = httpx.request(method, f"{world.url}{path}", timeout=15, **extra)
    assert 400 <= response.status_code < 500, (response.status_code, response.text[:300])
    assert httpx.get(f"{world.url}/health", timeout=5).status_code == 200


def _operations(url: str) -> list:
    import re

    schema = schemathesis.openapi.from_url(f"{url}/openapi.json")
    found = [result.ok() for result in schema.get_all_operations()]
    return [op for op in found if not re.match(STREAMS, op.path)]


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_schemathesis_finds_no_server_error_and_no_schema_violation(world, mode) -> None:
    """Bounded examples of every operation but the endless streams, against the live gateway
    in front of the real services: 0 responses >= 500, 0 bodies off their documented schema."""
    operations = _operations(world.url)
    failures: list[str] = []
    calls = 0
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(max_examples=8, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))  # fmt: skip
        def call(case) -> None:
            nonlocal calls
            calls += 1
            try:
                case.call_and_validate(
                    base_url=world.url,
                    timeout=15,
                    checks=[not_a_server_error, response_schema_conformance],
                )
            except FailureGroup as group:  # every failed check of this call
                failures.append(f"{case.method} {case.path}: {str(group)[:400]}")

        try:
            call()
        except Unsatisfiable:
            assert mode is GenerationMode.NEGATIVE, operation.path  # nothing invalid to send
    assert calls >= 3 * len(operations)
    assert not failures, failures
    control(world.session, "clear_fault")
    _every_service_answers(world)
