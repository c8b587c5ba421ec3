"""Schemathesis against the OpenAPI schema (no 5xx), and bearer-token auth, with a fake robot,
language service and policy token on a real loopback Zenoh network."""

from __future__ import annotations

import re
from collections.abc import Iterator

import cv2
import httpx
import numpy as np
import pytest
import schemathesis
from gw_helpers import fakes, gateway, wait_alive
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from bivla import keys
from bivla.bus import BusSettings, Presence, open_session
from bivla.codec import encode
from bivla.messages import ControlAction, Frame, FrameEncoding

pytestmark = [pytest.mark.network, pytest.mark.slow]
TOKEN = "correct horse battery staple"
RIGHT = {"Authorization": f"Bearer {TOKEN}"}
STREAMS = r"^/(events|cameras/\{name\}/stream)$"


def _publish_frames(session) -> None:
    _, jpeg = cv2.imencode(".jpg", np.full((126, 224, 3), 128, np.uint8))
    for camera in keys.CAMERAS:
        frame = Frame(
            time=0.0,
            seq=1,
            camera=camera,
            encoding=FrameEncoding.JPEG,
            width=224,
            height=126,
            data=jpeg.tobytes(),
        )
        session.put(keys.camera(camera), encode(frame))


@pytest.fixture(scope="module")
def world(router_endpoint: str) -> Iterator[tuple[str, object]]:
    """Gateway with a token; fake robot, language and a policy token; one frame per camera."""
    bus = BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)
    with fakes(bus) as (robot, _), open_session(bus) as session, Presence(session, "policy"):
        with gateway(bus, token=TOKEN) as url:
            for service in ("robot", "language", "policy"):
                wait_alive(url, service, timeout=10)
            _publish_frames(session)
            yield url, robot


def _operations(url: str) -> list:
    schema = schemathesis.openapi.from_url(f"{url}/openapi.json")
    found = [result.ok() for result in schema.get_all_operations()]
    return [op for op in found if not re.match(STREAMS, op.path)]


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_schemathesis_finds_no_server_error(world, mode: GenerationMode) -> None:
    """Every operation but the endless streams, valid and invalid data, bounded examples."""
    url, _ = world
    operations = _operations(url)
    assert {op.path for op in operations} >= {"/instructions", "/episodes", "/status"}
    seen: list[int] = []
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(
            max_examples=15, deadline=None, database=None, suppress_health_check=list(HealthCheck)
        )
        def call(case) -> None:
            response = case.call(base_url=url, headers=RIGHT, timeout=10)
            seen.append(response.status_code)
            assert response.status_code < 500, (case.method, case.path, case.body, response.text)

        try:
            call()
        except Unsatisfiable:
            # No invalid request exists for an operation without inputs (GET /health).
            assert mode is GenerationMode.NEGATIVE and operation.path == "/health"
    assert len(seen) >= 4 * len(operations)
    assert any(code == 422 for code in seen) and any(code == 200 for code in seen)


MUTATIONS = [
    ("/instructions", {"text": "put ball upward"}),
    ("/episodes", {"task": "two-target", "condition": "up"}),
    ("/episodes/stop", None),
    ("/estop", None),
    ("/faults/clear", None),
]


@pytest.mark.parametrize(("path", "body"), MUTATIONS)
def test_mutations_need_the_token(world, path: str, body: dict | None) -> None:
    url, robot = world
    before = list(robot.requests)
    wrong = {"Authorization": "Bearer nope"}
    for headers in ({}, wrong, {"Authorization": TOKEN}, {"Authorization": f"Basic {TOKEN}"}):
        reply = httpx.post(f"{url}{path}", json=body, headers=headers, timeout=10)
        assert reply.status_code == 401, (headers, reply.text)
        assert reply.headers["www-authenticate"] == "Bearer"
    invalid = httpx.post(f"{url}{path}", json={"bad": 1}, timeout=10)
    assert invalid.status_code == 401, "auth is checked before the body"
    assert robot.requests == before, "a refused request reached the robot"
    reply = httpx.post(f"{url}{path}", json=body, headers=RIGHT, timeout=10)
    assert reply.status_code in (200, 409), reply.text
    assert len(robot.requests) > len(before)


def test_reads_stay_open(world) -> None:
    url, robot = world
    for path in (
        "/status",
        "/health",
        "/",
        "/docs",
        "/openapi.json",
        "/static/app.js",
        "/cameras/overhead.jpg",
    ):
        assert httpx.get(f"{url}{path}", timeout=10).status_code == 200, path
    assert httpx.get(f"{url}/status", timeout=10).json()["robot"]["robot"] == "omx0"
    assert ControlAction.STATUS in [action for action, _ in robot.requests]


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_the_api_docs_load_their_assets_from_the_gateway(world, page: str) -> None:
    """Offline, a page that loads Swagger UI or ReDoc from a CDN is blank: every script and
    style sheet of the docs pages comes from the gateway itself."""
    url, _ = world
    html = httpx.get(f"{url}{page}", timeout=10).text
    assets = re.findall(r'(?:src|href)="([^"]+\.(?:js|css))"', html)
    assert assets, html[:300]
    for asset in assets:
        assert asset.startswith("/"), f"{page} loads {asset} from elsewhere"
        reply = httpx.get(f"{url}{asset}", timeout=10)
        assert reply.status_code == 200 and len(reply.content) > 10_000, asset


def test_cors_is_off_unless_configured(world) -> None:
    url, _ = world
    reply = httpx.options(
        f"{url}/instructions",
        timeout=10,
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert "access-control-allow-origin" not in reply.headers
