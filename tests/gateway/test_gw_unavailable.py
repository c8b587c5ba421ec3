"""503 naming the service that is not there, and nothing half-done (fake services on a real
loopback Zenoh network)."""

from __future__ import annotations

import time

import httpx
import pytest
from gw_helpers import fakes, gateway, wait_alive

from bivla import keys
from bivla.bus import BusSettings, Subscription, open_session
from bivla.messages import ControlAction, Instruction

pytestmark = [pytest.mark.network]


@pytest.fixture()
def bus_settings(router_endpoint: str) -> BusSettings:
    return BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)


def test_language_down_publishes_nothing_and_leaves_the_robot_alone(bus_settings) -> None:
    with fakes(bus_settings, language=False) as (robot, _), gateway(bus_settings) as url:
        wait_alive(url, "robot", timeout=10)
        with open_session(bus_settings) as session:
            heard: list[Instruction] = []
            with Subscription(
                session, keys.INSTRUCTION, lambda r: heard.append(r.message), Instruction
            ):
                begin = time.monotonic()
                reply = httpx.post(
                    f"{url}/instructions", json={"text": "put ball upward"}, timeout=10
                )
                took = time.monotonic() - begin
                episode = {"task": "two-target", "condition": "up", "instruction": "put ball up"}
                second = httpx.post(f"{url}/episodes", json=episode, timeout=10)
                time.sleep(0.3)
    assert reply.status_code == 503 and reply.json()["service"] == "language", reply.text
    assert "language service not reachable" in reply.json()["detail"]
    assert took < 1.0, f"took {took:.2f} s to say the language service is down"
    assert second.status_code == 503 and second.json()["service"] == "language"
    assert heard == [] and robot.mutations() == []


def test_robot_down_is_503_for_actions_and_null_in_status(bus_settings) -> None:
    with gateway(bus_settings) as url:
        for path, body in [
            ("/instructions", {"text": "put ball upward"}),
            ("/episodes", {"task": "two-source", "condition": "down"}),
            ("/estop", None),
            ("/episodes/stop", None),
            ("/faults/clear", None),
        ]:
            reply = httpx.post(f"{url}{path}", json=body, timeout=10)
            assert reply.status_code == 503, (path, reply.text)
            assert reply.json()["service"] == "robot" and "not reachable" in reply.text
        status = httpx.get(f"{url}/status", timeout=10).json()
        assert status["robot"] is None and "robot" in status["robot_error"]
        assert not status["services"]["robot"]["alive"] and status["services"]["gateway"]["alive"]
        camera = httpx.get(f"{url}/cameras/overhead.jpg", timeout=10)
        assert camera.status_code == 503 and "no overhead frame" in camera.text


def test_the_robot_refusing_maps_to_409_with_its_reason(bus_settings) -> None:
    with fakes(bus_settings) as (robot, _), gateway(bus_settings) as url:
        wait_alive(url, "robot", timeout=10)
        reply = httpx.post(f"{url}/episodes/stop", timeout=10)
        assert reply.status_code == 409 and reply.json()["detail"] == "no episode is running"
        assert httpx.post(f"{url}/estop", timeout=10).json()["status"]["mode"] == "fault"
        assert robot.mutations() == [ControlAction.STOP, ControlAction.ESTOP]


def test_cors_only_for_configured_origins(bus_settings) -> None:
    allowed = "http://console.example"
    with gateway(bus_settings, cors_origins=[allowed]) as url:
        for origin, expected in ((allowed, allowed), ("http://evil.example", None)):
            reply = httpx.options(
                f"{url}/instructions",
                timeout=10,
                headers={"Origin": origin, "Access-Control-Request-Method": "POST"},
            )
            assert reply.headers.get("access-control-allow-origin") == expected, origin


def test_status_polling_does_not_hammer_the_robot(bus_settings) -> None:
    with fakes(bus_settings) as (robot, _), gateway(bus_settings) as url:
        wait_alive(url, "robot", timeout=10)
        with httpx.Client(base_url=url, timeout=10) as client:
            begin = time.monotonic()
            for _ in range(40):
                assert client.get("/status").json()["robot"]["mode"] == "hold"
            took = time.monotonic() - begin
            queries = [a for a, _ in robot.requests if a is ControlAction.STATUS]
            assert len(queries) <= took / 0.1 + 2, f"{len(queries)} queries in {took:.2f} s"
            assert client.post("/estop").status_code == 200
            assert client.get("/status").json()["robot"]["mode"] == "fault", "served stale"
