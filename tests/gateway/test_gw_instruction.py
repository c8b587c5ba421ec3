"""An instruction is embedded once, by the language service, and that embedding reaches the
policy: over a real loopback Zenoh network with the real robot (a subprocess), the real
language service and gateway (in-process, so the encoder's work can be counted) and a policy
that records what it is asked."""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from gw_helpers import gateway, start, stop, wait_alive, wait_until

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, open_session
from bivla.messages import ActionChunk, ControlAction, Observation, RobotMode
from bivla.robot_client import RobotClient
from services.language.cache import EmbeddingCache
from services.language.main import serve
from services.language.service import LanguageService, ServiceStats
from services.language.settings import LanguageSettings
from services.language.validation import TextLimits

pytestmark = [pytest.mark.network, pytest.mark.slow]


class RecordingPolicy:
    """Answers ``bivla/policy/chunk`` with chunks that hold the follower; keeps what it saw."""

    def __init__(self) -> None:
        self.seen: list[Observation] = []

    def __call__(self, observation: Observation, key: str) -> ActionChunk:
        self.seen.append(observation)
        row = np.concatenate([observation.follower[0], np.zeros(10)])
        return ActionChunk(seq=observation.seq, time=observation.time, dt=0.01,
                           actions=np.tile(row, (20, 1)), model_id="recording")  # fmt: skip

    def asked_with(self, text: str) -> list[Observation]:
        return [o for o in self.seen if o.instruction == text]


@dataclasses.dataclass
class World:
    url: str
    bus: BusSettings
    language: LanguageService
    policy: RecordingPolicy


@pytest.fixture(scope="module")
def world(router_endpoint: str) -> Iterator[World]:
    """Robot (lockstep) subprocess; language service (cache off: every embedding is computed),
    recording policy and gateway in this process."""
    from services.language.encoders import create_encoder

    bus = BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)
    env = dict(os.environ, BIVLA_ZENOH_CONNECT=router_endpoint, BIVLA_ZENOH_MODE="client")
    robot = start(["robot", "--clock", "lockstep"], env)
    language = LanguageService(create_encoder("minilm"), EmbeddingCache(0), TextLimits())
    stopping, ready = threading.Event(), threading.Event()
    thread = threading.Thread(
        target=serve, args=(LanguageSettings(), bus, stopping),
        kwargs={"service": language, "ready": ready}, daemon=True,
    )  # fmt: skip
    thread.start()
    policy = RecordingPolicy()
    try:
        assert ready.wait(60), "the language service did not start"
        with (
            open_session(bus) as session,
            Service(session, keys.POLICY_CHUNK, Observation, policy),
            Presence(session, "policy"),
            gateway(bus) as url,
        ):
            for service in ("robot", "language", "policy"):
                wait_alive(url, service)
            yield World(url, bus, language, policy)
    finally:
        stopping.set()
        thread.join(5)
        stop(robot)
    assert robot.returncode == 0, robot.stderr.read()


def _work(stats: ServiceStats, before: ServiceStats) -> tuple[int, int]:
    """(embed requests answered, texts encoded) since ``before``."""
    return stats.requests - before.requests, stats.encoded - before.encoded


def _post(url: str, path: str, body: dict[str, Any]) -> dict[str, Any]:
    reply = httpx.post(f"{url}{path}", json=body, timeout=30)
    assert reply.status_code == 200, reply.text
    return reply.json()


def test_an_http_instruction_is_embedded_once_and_reaches_the_policy(world: World) -> None:
    text = "put ball upward"
    before = dataclasses.replace(world.language.stats)
    episode = {"task": "two-target", "condition": "up", "mode": "autonomous", "instruction": text}
    started = _post(world.url, "/episodes", episode)
    asked = wait_until(lambda: world.policy.asked_with(text), 30, "a chunk request")
    _post(world.url, "/episodes/stop", {})
    time.sleep(0.3)  # a second embedding (a subscriber, a retry) would be counted by now
    assert _work(world.language.stats, before) == (1, 1)
    expected = world.language.encoder.encode([text])[0]
    assert started["instruction"]["encoder"] == "minilm" == asked[0].encoder
    np.testing.assert_allclose(asked[0].embedding, expected, atol=1e-6)


def test_a_text_only_set_instruction_is_embedded_once_by_the_robot_s_request(world) -> None:
    """The ``bivla run`` / ``RobotClient.set_instruction`` path: no embedding in the request,
    so the robot asks the language service, once."""
    text = "put ball downward"
    before = dataclasses.replace(world.language.stats)
    with open_session(world.bus) as session, RobotClient(session) as client:
        client.reset("two-target", "down", 1)
        assert client.set_instruction(text).encoder == "minilm"
        client.start(RobotMode.AUTONOMOUS)
        asked = wait_until(lambda: world.policy.asked_with(text), 30, "a chunk request")
        client.control(ControlAction.STOP)
    time.sleep(0.3)
    assert _work(world.language.stats, before) == (1, 1)
    expected = world.language.encoder.encode([text])[0]
    np.testing.assert_allclose(asked[0].embedding, expected, atol=1e-6)
    assert all(o.encoder == "minilm" for o in asked)
