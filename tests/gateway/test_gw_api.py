"""The HTTP API over a real loopback Zenoh network with the real robot and language services."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from typing import Any

import cv2
import httpx
import numpy as np
import pytest
from gw_helpers import SseReader, gateway, start, stop, wait_alive, wait_until

from bivla import keys
from bivla.bus import BusSettings, Subscription, open_session
from bivla.messages import Event, Instruction

pytestmark = [pytest.mark.network, pytest.mark.slow]


@pytest.fixture(scope="module")
def network(router_endpoint: str) -> Iterator[tuple[str, BusSettings]]:
    """Robot (lockstep) and language service as subprocesses, the gateway in-process."""
    env = dict(
        os.environ,
        BIVLA_ZENOH_CONNECT=router_endpoint,
        BIVLA_ZENOH_MODE="client",
        HF_HUB_OFFLINE="1",
        TRANSFORMERS_OFFLINE="1",
    )
    robot = start(["robot", "--clock", "lockstep"], env)
    language = start([], env, module="services.language")
    bus = BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with gateway(bus) as url:
            wait_alive(url, "robot")
            wait_alive(url, "language", timeout=120)
            yield url, bus
    finally:
        took = stop(robot), stop(language)
    assert robot.returncode == 0, robot.stderr.read()
    assert max(took) < 2.0, f"services took {took} s to exit"


def robot_status(url: str) -> dict[str, Any]:
    return httpx.get(f"{url}/status", timeout=10).json()["robot"]


def post(url: str, path: str, body: Any = None, **kwargs: Any) -> httpx.Response:
    """POST ``body`` as JSON (bytes: as they are, with a JSON content type)."""
    if isinstance(body, bytes):
        headers = {"Content-Type": "application/json"}
        return httpx.post(f"{url}{path}", content=body, headers=headers, timeout=30, **kwargs)
    return httpx.post(f"{url}{path}", json=body, timeout=30, **kwargs)


BAD_REQUESTS = [
    ("/instructions", {}, 422, "text"),
    ("/instructions", {"text": ""}, 422, "empty"),
    ("/instructions", {"text": "   "}, 422, "empty"),
    ("/instructions", {"text": "a" * 201}, 422, "at most 200"),
    ("/instructions", {"text": "put\nball"}, 422, "not printable"),
    ("/instructions", {"text": "put\tball"}, 422, "not printable"),
    ("/instructions", {"text": "put\u0000ball"}, 422, "not printable"),
    ("/instructions", {"text": "\u202eput ball"}, 422, "not printable"),
    ("/instructions", b'{"text": "\\ud800 lone surrogate"}', 422, "valid string"),
    ("/instructions", {"text": 5}, 422, "string"),
    ("/instructions", {"text": "ok", "robot": "omx9"}, 422, "unknown robot"),
    ("/instructions", {"text": "ok", "extra": 1}, 422, "extra"),
    ("/instructions", ["put ball upward"], 422, ""),
    ("/episodes", {"task": "juggling", "condition": "up"}, 422, "unknown task"),
    ("/episodes", {"task": "two-target", "condition": "sideways"}, 422, "no condition"),
    ("/episodes", {"task": "two-target", "condition": "up", "seed": -1}, 422, "greater"),
    ("/episodes", {"task": "two-target", "condition": "up", "seed": 2**40}, 422, "less"),
    ("/episodes", {"task": "two-target", "condition": "up", "mode": "hold"}, 422, "teleop"),
    ("/episodes", {"task": "two-target", "condition": "up", "robot": "a/b"}, 422, "unknown robot"),
    ("/episodes", {"task": "two-target", "condition": "up", "instruction": ""}, 422, "empty"),
    ("/episodes", {"condition": "up"}, 422, "task"),
    ("/episodes", {"task": "two-target", "condition": "up", "time_limit": 0}, 422, "greater"),
    ("/episodes/stop", {"robot": "omx9"}, 422, "unknown robot"),
    ("/estop", {"robot": "omx9"}, 422, "unknown robot"),
    ("/estop", {"robot": 3}, 422, "string"),
    ("/estop", {"nope": 1}, 422, "extra"),
    ("/faults/clear", {"robot": "omx9"}, 422, "unknown robot"),
]
BAD_READS = [
    ("/status?robot=omx9", 422),
    ("/cameras/nope.jpg", 422),
    ("/cameras/overhead.jpg?robot=omx9", 422),
    ("/cameras/nope/stream", 422),
    ("/events?joints=maybe", 422),
]


def test_bad_input_is_refused_with_a_reason_and_changes_nothing(network) -> None:
    url, bus = network
    before = robot_status(url)
    with open_session(bus) as session:
        seen: list[Event] = []
        with Subscription(session, keys.events(), lambda r: seen.append(r.message), Event):
            for path, body, code, words in BAD_REQUESTS:
                reply = post(url, path, body)
                assert reply.status_code == code, (path, body, reply.text)
                assert words in reply.text, (path, body, reply.text)
            for path, code in BAD_READS:
                assert httpx.get(f"{url}{path}", timeout=10).status_code == code, path
            malformed = httpx.post(
                f"{url}/episodes",
                content=b"{nope",
                timeout=10,
                headers={"Content-Type": "application/json"},
            )
            assert malformed.status_code == 422
            huge = {"text": "put ball upward", "pad": "x" * 20_000}
            assert post(url, "/instructions", huge).status_code == 413
            chunks = (b"x" * 4096 for _ in range(10))  # no Content-Length: counted while read
            chunked = httpx.post(
                f"{url}/instructions",
                content=chunks,
                timeout=10,
                headers={"Content-Type": "application/json"},
            )
            assert chunked.status_code == 413
            time.sleep(0.3)
    assert robot_status(url) | {"sim_time": 0} == before | {"sim_time": 0}
    assert [e.kind.value for e in seen if e.kind.value != "mode_changed"] == []


def test_instruction_reaches_the_robot_and_is_announced(network) -> None:
    url, bus = network
    with open_session(bus) as session:
        heard: list[Any] = []
        subs = [
            Subscription(session, keys.INSTRUCTION, lambda r: heard.append(r.message), Instruction),
            Subscription(session, keys.events(), lambda r: heard.append(r.message), Event),
        ]
        time.sleep(0.3)
        reply = post(url, "/instructions", {"text": "  put ball downward "})
        assert reply.status_code == 200, reply.text
        body = reply.json()
        assert body["text"] == "put ball downward"
        assert (body["encoder"], body["dim"], body["robot"]) == ("minilm", 384, "omx0")

        def published() -> list[Instruction]:
            return [m for m in heard if isinstance(m, Instruction)]

        def robot_events() -> list[Event]:
            return [m for m in heard if isinstance(m, Event) and m.kind.value == "instruction"]

        # two messages on two paths: their order of arrival is not defined
        wait_until(published, 10, "the gateway's instruction")
        wait_until(robot_events, 10, "the robot's instruction event")
        time.sleep(0.2)  # a duplicate would arrive about now
        for sub in subs:
            sub.close()
    assert [(m.id, m.text) for m in published()] == [(body["id"], "put ball downward")]
    assert robot_events()[0].detail["id"] == body["id"]
    status = robot_status(url)
    assert (status["instruction"], status["encoder"]) == ("put ball downward", "minilm")


def test_sse_delivers_the_phase_events_of_an_episode(network) -> None:
    url, _ = network
    reader = SseReader(f"{url}/events")
    body = {"task": "two-target", "condition": "up", "seed": 3, "instruction": "put ball upward"}
    reply = post(url, "/episodes", body)
    assert reply.status_code == 200, reply.text
    started = reply.json()
    assert started["status"]["mode"] == "teleop" and started["instruction"]["encoder"] == "minilm"
    wait_until(lambda: reader.named("episode_ended"), 90, "episode_ended over SSE")
    reader.close()
    episode = started["status"]["episode"]
    assert [e["phase"] for e in reader.named("phase") if e["episode"] == episode] == [
        "pick",
        "move",
        "place",
    ]
    assert reader.named("episode_ended")[0]["outcome"] == "success"
    assert reader.named("episode_started")[0]["detail"]["instruction"] == "put ball upward"
    delays = [received - data["wall_time"] for _, data, received in reader.events]
    assert 0 <= float(np.median(delays)) < 0.5


def test_an_episode_time_limit_ends_it_in_timeout(network) -> None:
    url, _ = network
    reader = SseReader(f"{url}/events")
    body = {"task": "two-source", "condition": "up", "seed": 4, "time_limit": 0.4}
    reply = post(url, "/episodes", body)
    assert reply.status_code == 200, reply.text
    wait_until(lambda: reader.named("episode_ended"), 60, "episode_ended over SSE")
    reader.close()
    ended = reader.named("episode_ended")[0]
    assert ended["outcome"] == "timeout" and abs(ended["detail"]["duration"] - 0.4) < 0.02


def test_status_shows_services_and_the_robot(network) -> None:
    url, _ = network
    status = httpx.get(f"{url}/status", timeout=10).json()
    services = status["services"]
    assert all(services[s]["alive"] for s in ("robot", "language", "gateway"))
    assert not services["policy"]["alive"] and not services["recorder"]["alive"]
    assert not any(s["stalled"] for s in services.values())
    assert status["robot"]["mode"] == "hold" and status["robot"]["clock"] == "lockstep"

    def health() -> dict[str, Any]:
        return httpx.get(f"{url}/health", timeout=5).json()

    # The SSE client of the previous test hung up: the gateway noticed and let it go.
    wait_until(lambda: health()["sse_clients"] == 0, 5, "the SSE listener to leave")
    assert health() == {
        "status": "ok",
        "zenoh": True,
        "sse_clients": 0,
        "dropped_presence": 0,  # a normal system says nothing the tables refuse
        "dropped_frames": 0,
    }


def test_cameras_serve_the_latest_jpeg_and_an_mjpeg_stream(network) -> None:
    url, _ = network
    reply = httpx.get(f"{url}/cameras/gripper.jpg", timeout=10)
    assert reply.status_code == 200 and reply.headers["content-type"] == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(reply.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (126, 224, 3) and image.std() > 5
    post(url, "/episodes", {"task": "two-source", "condition": "down", "seed": 1})
    data = b""
    with httpx.stream("GET", f"{url}/cameras/overhead/stream", timeout=10) as stream:
        assert stream.headers["content-type"].startswith("multipart/x-mixed-replace")
        for chunk in stream.iter_bytes():
            data += chunk
            if data.count(b"--frame\r\n") >= 3:
                break
    assert data.count(b"\xff\xd8") >= 2  # JPEG start markers
    assert post(url, "/episodes/stop").status_code == 200


def test_conflicts_are_409_and_estop_latches(network) -> None:
    url, _ = network
    wait_until(lambda: robot_status(url)["episode"] is None, 30, "no running episode")
    episode = {"task": "two-target", "condition": "down", "seed": 2}
    assert post(url, "/episodes", episode).status_code == 200
    running = robot_status(url)
    busy = post(url, "/episodes", episode | {"seed": 7})
    assert busy.status_code == 409 and "is running" in busy.json()["detail"]
    assert robot_status(url)["episode"] == running["episode"]
    stopped = post(url, "/estop")
    assert stopped.status_code == 200 and stopped.json()["status"]["mode"] == "fault"
    refused = post(url, "/episodes", episode)
    assert refused.status_code == 409 and "fault" in refused.json()["detail"]
    assert post(url, "/episodes/stop").status_code == 409
    cleared = post(url, "/faults/clear")
    assert cleared.status_code == 200 and cleared.json()["status"]["mode"] == "hold"
    assert post(url, "/faults/clear").status_code == 409
    assert robot_status(url)["last_outcome"] == "fault"


def test_autonomous_without_a_policy_is_503_and_changes_nothing(network) -> None:
    url, _ = network
    before = robot_status(url)
    body = {"task": "three-ball", "condition": "up", "seed": 9, "mode": "autonomous"}
    reply = post(url, "/episodes", body)
    assert reply.status_code == 503 and reply.json()["service"] == "policy"
    after = robot_status(url)
    assert (after["task"], after["seed"], after["episode"]) == (
        before["task"],
        before["seed"],
        None,
    )
