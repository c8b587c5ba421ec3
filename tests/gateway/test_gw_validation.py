"""422s that name the field, whatever the body holds: NaN and infinities (which Python's JSON
parser accepts and JSON cannot carry back) once made the error reply itself fail (500). The
app runs in-process without its lifespan: a refused body never reaches the bus."""

from __future__ import annotations

import math

import pytest
from starlette.testclient import TestClient

from bivla.bus import BusSettings
from services.gateway.app import create_app
from services.gateway.responses import json_safe
from services.gateway.settings import GatewaySettings

JSON = {"Content-Type": "application/json"}
EPISODE = '{"task": "two-target", "condition": "up", '


@pytest.fixture(scope="module")
def client() -> TestClient:
    app = create_app(GatewaySettings(), BusSettings())
    # not entered: no lifespan, no Zenoh session; a loopback Host, as a browser on it sends
    return TestClient(app, base_url="http://127.0.0.1:8080", raise_server_exceptions=False)


@pytest.mark.parametrize(
    ("path", "body", "field", "echo"),
    [
        ("/episodes", EPISODE + '"time_limit": NaN}', ["body", "time_limit"], "NaN"),
        ("/episodes", EPISODE + '"time_limit": Infinity}', ["body", "time_limit"], "Infinity"),
        ("/episodes", EPISODE + '"seed": -Infinity}', ["body", "seed"], "-Infinity"),
        ("/episodes", EPISODE + '"robot": NaN}', ["body", "robot"], "NaN"),
        ("/estop", '{"nope": NaN}', ["body", "nope"], "NaN"),
        ("/instructions", '{"text": "put ball upward", "pad": [1, NaN]}', ["body", "pad"], None),
    ],
)
def test_nan_or_infinity_in_a_body_is_a_422_naming_the_field(
    client: TestClient, path: str, body: str, field: list[str], echo: str | None
) -> None:
    reply = client.post(path, content=body.encode(), headers=JSON)
    assert reply.status_code == 422, reply.text
    (error,) = reply.json()["detail"]
    assert error["loc"] == field
    if echo is not None:
        assert error["input"] == echo


def test_a_non_finite_time_limit_says_it_is_not_a_finite_number(client: TestClient) -> None:
    body = (EPISODE + '"time_limit": NaN}').encode()
    reply = client.post("/episodes", content=body, headers=JSON)
    assert reply.json()["detail"][0]["msg"] == "Input should be a finite number"


def test_json_safe_names_every_non_finite_float_and_keeps_the_rest() -> None:
    data = {"a": [math.nan, {"b": math.inf}], "c": (-math.inf, 1.5), "d": "NaN", "e": None}
    assert json_safe(data) == {
        "a": ["NaN", {"b": "Infinity"}], "c": ["-Infinity", 1.5], "d": "NaN", "e": None
    }  # fmt: skip
