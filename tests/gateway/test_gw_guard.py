"""Without a token, other web pages cannot drive the robot: a foreign Host (DNS rebinding) is
refused, a mutation from another origin is refused, a body that is not JSON is refused; the
gateway's own page still works. The rules as pure logic, then over a real loopback network
with a fake robot."""

from __future__ import annotations

import httpx
import pytest
from gw_helpers import fakes, gateway, wait_alive

from bivla.bus import BusSettings
from bivla.messages import ControlAction
from services.gateway.guard import RequestRules, content_type_problem, host_name, origin_of
from services.gateway.settings import GatewaySettings

JSON = {"content-type": "application/json", "content-length": "2"}
HOST = {"host": "127.0.0.1:8080"}
OWN = {**HOST, "origin": "http://127.0.0.1:8080", **JSON}


@pytest.mark.parametrize(
    ("header", "name"),
    [
        ("127.0.0.1:8080", "127.0.0.1"),
        ("LocalHost", "localhost"),
        ("[::1]:8080", "::1"),
        ("[::1]", "::1"),
        ("evil.example:8080", "evil.example"),
        ("", ""),
    ],
)
def test_host_name_drops_the_port(header: str, name: str) -> None:
    assert host_name(header) == name


@pytest.mark.parametrize(
    ("url", "origin"),
    [
        ("http://127.0.0.1:8080", "http://127.0.0.1:8080"),
        ("http://127.0.0.1:8080/static/index.html?x=1", "http://127.0.0.1:8080"),
        ("HTTPS://Console.Example", "https://console.example"),
        ("null", None),
        ("file:///home/me/page.html", None),
        ("http://[::1", None),
    ],
)
def test_origin_of_a_url(url: str, origin: str | None) -> None:
    assert origin_of(url) == origin


def test_allowed_hosts_are_loopback_the_bind_address_and_the_extra_names() -> None:
    rules = RequestRules.of(GatewaySettings(host="10.0.0.5", allowed_hosts="robot.lan"))
    assert rules.hosts == {"localhost", "127.0.0.1", "::1", "10.0.0.5", "robot.lan"}
    assert RequestRules.of(GatewaySettings(host="0.0.0.0")).hosts == {
        "localhost", "127.0.0.1", "::1"
    }  # fmt: skip
    assert RequestRules.of(GatewaySettings(token="t")).hosts is None


NO_TOKEN = RequestRules.of(GatewaySettings())


@pytest.mark.parametrize(
    ("method", "headers", "status", "words"),
    [
        ("GET", {"host": "evil.example:8080"}, 400, "Host 'evil.example:8080' is not allowed"),
        ("POST", {**OWN, "host": "evil.example:8080"}, 400, "ALLOWED_HOSTS"),
        ("GET", {}, 400, "Host '' is not allowed"),
        ("POST", {**OWN, "origin": "http://evil.example"}, 403, "'http://evil.example' is not"),
        ("POST", {**OWN, "origin": "null"}, 403, "cross-origin"),
        ("POST", {**OWN, "origin": "http://127.0.0.1:9999"}, 403, "cross-origin"),
        ("POST", {**HOST, **JSON, "referer": "http://evil.example/x"}, 403, "cross-origin"),
        ("POST", {**OWN, "content-type": "text/plain"}, 415, "'text/plain' is not accepted"),
        ("POST", {**OWN, "content-type": "application/x-www-form-urlencoded"}, 415, "json"),
        ("POST", {**OWN, "content-type": "multipart/form-data; boundary=x"}, 415, "json"),
        ("POST", {**HOST, "content-length": "2"}, 415, "needs Content-Type"),
        ("POST", {**HOST, "transfer-encoding": "chunked"}, 415, "needs Content-Type"),
        ("PUT", {**OWN, "origin": "http://evil.example"}, 403, "cross-origin"),
    ],
)
def test_without_a_token_these_are_refused(
    method: str, headers: dict, status: int, words: str
) -> None:
    refused = NO_TOKEN.refusal(method, headers)
    assert refused is not None and refused[0] == status and words in refused[1], refused


@pytest.mark.parametrize(
    ("method", "headers"),
    [
        ("POST", OWN),  # the operator's page: same origin, JSON
        ("POST", {**OWN, "content-type": "application/json; charset=utf-8"}),
        ("POST", {**OWN, "content-type": "application/merge-patch+json"}),
        ("POST", {**HOST, **JSON, "referer": "http://127.0.0.1:8080/"}),
        ("POST", {**HOST, **JSON}),  # curl, httpx, the CLI: no Origin, no Referer
        ("POST", HOST),  # a bodiless action needs no content type
        ("POST", {"host": "localhost:8080", "origin": "http://localhost:8080"}),
        ("POST", {"host": "[::1]:8080", "origin": "http://[::1]:8080"}),
        ("GET", {**HOST, "origin": "http://evil.example"}),  # reads stay open
        ("OPTIONS", {**HOST, "origin": "http://evil.example"}),  # CORS preflight
    ],
)
def test_without_a_token_these_pass(method: str, headers: dict) -> None:
    assert NO_TOKEN.refusal(method, headers) is None


def test_a_cors_origin_may_post_and_a_token_turns_the_page_checks_off() -> None:
    console = {**OWN, "origin": "https://console.example"}
    rules = RequestRules.of(GatewaySettings(cors_origins="https://console.example/"))
    assert rules.refusal("POST", console) is None
    assert rules.refusal("POST", {**OWN, "origin": "https://other.example"})[0] == 403
    with_token = RequestRules.of(GatewaySettings(token="secret"))
    assert with_token.refusal("POST", {**console, "host": "robot.lan:8080"}) is None
    assert with_token.refusal("POST", {**console, "content-type": "text/plain"})[0] == 415


def test_content_type_problem_is_none_only_for_json_or_no_body() -> None:
    assert content_type_problem({}) is None
    assert content_type_problem({"content-length": "0"}) is None
    assert content_type_problem({"content-type": "text/plain", "content-length": "0"})


@pytest.fixture()
def bus_settings(router_endpoint: str) -> BusSettings:
    return BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)


ACTIONS = ["/estop", "/faults/clear", "/episodes/stop"]


@pytest.mark.network
def test_another_page_cannot_drive_the_robot_and_the_own_page_can(bus_settings) -> None:
    with fakes(bus_settings, language=False) as (robot, _), gateway(bus_settings) as url:
        wait_alive(url, "robot", timeout=10)
        evil = {"Origin": "http://evil.example", "Content-Type": "text/plain"}
        for path in ACTIONS:  # a form or fetch(..., {mode: "no-cors"}) from another site
            reply = httpx.post(f"{url}{path}", content=b"{}", headers=evil, timeout=10)
            assert reply.status_code == 403, (path, reply.text)
            json_evil = {"Origin": "http://evil.example"}
            assert httpx.post(f"{url}{path}", json={}, headers=json_evil).status_code == 403
        rebound = {"Host": f"evil.example:{url.rsplit(':', 1)[1]}"}
        assert httpx.get(f"{url}/status", headers=rebound, timeout=10).status_code == 400
        assert httpx.get(f"{url}/", headers=rebound, timeout=10).status_code == 400
        plain = httpx.post(f"{url}/estop", content=b"{}", headers={"Content-Type": "text/plain"})
        assert plain.status_code == 415, plain.text
        assert robot.mutations() == [], "a refused request reached the robot"
        # What app.js sends (same-origin fetch POSTs carry Origin): every action works,
        # the e-stop first.
        page = {"Origin": url, "Referer": f"{url}/"}
        assert httpx.get(f"{url}/", headers=page, timeout=10).status_code == 200
        for path in ACTIONS:
            reply = httpx.post(f"{url}{path}", json={}, headers=page, timeout=10)
            assert reply.status_code in (200, 409), (path, reply.text)
    assert robot.mutations() == [
        ControlAction.ESTOP,
        ControlAction.CLEAR_FAULT,
        ControlAction.STOP,
    ]
