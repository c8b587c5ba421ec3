"""The gateway's pure parts: validation, catalog, event fan-out, presence table, errors."""

from __future__ import annotations

import asyncio
import time

import pytest

from bivla.errors import ConfigError
from bivla.settings import load_settings
from services.gateway.auth import token_matches
from services.gateway.catalog import QUICK_INSTRUCTIONS, TASKS, check_task, check_text
from services.gateway.errors import refusal
from services.gateway.routers.events import sse_frame
from services.gateway.settings import GatewaySettings
from services.gateway.state import EventHub, ServiceTable, SseItem, StatusCache


def test_catalog_matches_the_simulator_registry() -> None:
    from services.simulator.tasks import TASKS as SIM_TASKS
    from services.simulator.tasks import make_task

    assert set(TASKS) == set(SIM_TASKS)
    for name, conditions in TASKS.items():
        task = make_task(name)
        assert conditions == task.conditions
    paper = {make_task(n).instruction(c) for n in SIM_TASKS for c in TASKS[n]}
    assert set(QUICK_INSTRUCTIONS) == paper


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("", "empty"),
        ("   ", "empty"),
        ("x" * 201, "at most 200"),
        ("a\nb", "not printable"),
        ("a\x7fb", "not printable"),
        ("\u200bhidden", "not printable"),
        ("a\u2028b", "printable"),
    ],
)
def test_bad_texts_are_refused_with_the_reason(text: str, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        check_text(text)


def test_good_texts_pass_trimmed() -> None:
    assert check_text("  put ball upward ") == "put ball upward"
    assert check_text("x" * 200) == "x" * 200
    assert (
        check_text("setze den Ball nach oben, bitte (ß)") == "setze den Ball nach oben, bitte (ß)"
    )


def test_unknown_task_and_condition_name_the_known_ones() -> None:
    with pytest.raises(ValueError, match="known tasks: two-target, two-source, three-ball"):
        check_task("juggle", "up")
    with pytest.raises(ValueError, match="known: up, down"):
        check_task("three-ball", "left")
    check_task("three-ball", "down")


def test_refusals_split_into_conflicts_and_bad_values() -> None:
    assert refusal("episode e1 is running; stop it first").status == 409
    assert refusal("cannot start an episode: the robot is in fault (e-stop)").status == 409
    assert refusal("no episode is running").status == 409
    assert refusal("seed must be >= 0, got -1").status == 422
    assert refusal(None).status == 422


def test_token_comparison() -> None:
    assert token_matches("s3cret", "s3cret")
    assert not token_matches("s3cre", "s3cret")
    assert not token_matches("sécret", "s3cret")  # non-ASCII compares (as bytes) instead of raising


def test_settings_from_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BIVLA_GATEWAY_ROBOTS", "omx0, omx1")
    monkeypatch.setenv("BIVLA_GATEWAY_TOKEN", "")
    monkeypatch.setenv("BIVLA_GATEWAY_CORS_ORIGINS", "http://a.example,http://b.example")
    settings = load_settings(GatewaySettings)
    assert settings.robots == ["omx0", "omx1"] and settings.default_robot == "omx0"
    assert settings.token is None and settings.host == "127.0.0.1"
    assert settings.cors_origins == ["http://a.example", "http://b.example"]
    monkeypatch.setenv("BIVLA_GATEWAY_ROBOTS", "omx/0")
    with pytest.raises(ConfigError, match="BIVLA_GATEWAY_ROBOTS"):
        load_settings(GatewaySettings)


def test_token_is_secret() -> None:
    settings = GatewaySettings(token="hunter2")
    assert "hunter2" not in repr(settings) and settings.token.get_secret_value() == "hunter2"


def test_fan_out_is_bounded_per_listener_and_joints_are_opt_in() -> None:
    async def scenario() -> None:
        hub = EventHub(capacity=3)
        slow, fast, plotter = hub.listen(), hub.listen(), hub.listen(joints=True)
        for n in range(5):
            hub.publish("phase", {"n": n})
            fast.queue.get_nowait()
        hub.publish("joints", {"seq": 1})
        assert [slow.queue.get_nowait().data["n"] for _ in range(3)] == [2, 3, 4]
        assert slow.dropped == 2 and fast.dropped == 0 and fast.queue.empty()
        assert plotter.dropped == 3 and plotter.queue.qsize() == 3
        assert [i.event for i in hub.recent] == ["phase"] * 5
        hub.leave(slow)
        assert hub.listeners == 2

    asyncio.run(scenario())


def test_service_table_tokens_and_stalls() -> None:
    table = ServiceTable(("robot", "policy"))
    table.token("robot", "bivla/alive/robot/omx0", alive=True)
    table.heartbeat("robot", "omx0", stalled_s=0.1, state="ready")
    table.token("policy", "bivla/alive/policy/a1", alive=True)
    table.heartbeat("policy", "a1", stalled_s=9.0, state="ready")
    assert table.has_token("robot", "omx0") and not table.has_token("robot", "omx1")
    now = table.snapshot(stall_s=3.0)
    assert now["robot"]["alive"] and not now["robot"]["stalled"]
    assert now["policy"]["stalled"]
    later = table.snapshot(stall_s=3.0, now=now["robot"]["heartbeat_age_s"] + 1e10)
    assert later["robot"]["stalled"], "an old heartbeat means stalled"
    table.token("robot", "bivla/alive/robot/omx0", alive=False)
    assert not table.has_token("robot") and not table.snapshot(3.0)["robot"]["alive"]


def test_sse_frame_format() -> None:
    frame = sse_frame(SseItem(7, "phase", {"phase": "pick", "x": 1.5}))
    assert frame == 'id: 7\nevent: phase\ndata: {"phase":"pick","x":1.5}\n\n'


def test_status_cache_expires_and_ignores_values_older_than_an_event() -> None:
    cache = StatusCache(max_age=0.05)
    value, generation = cache.get("omx0")
    assert value is None
    cache.put("omx0", "fetched", generation)
    assert cache.get("omx0")[0] == "fetched"
    time.sleep(0.06)
    assert cache.get("omx0")[0] is None, "too old"
    _, generation = cache.get("omx0")
    cache.invalidate("omx0")  # an event arrived while the value was being fetched
    cache.put("omx0", "stale", generation)
    assert cache.get("omx0")[0] is None
    cache.put("omx0", "fresh", cache.get("omx0")[1])
    assert cache.get("omx0")[0] == "fresh" and cache.get("omx1")[0] is None


def test_the_http_robot_status_is_the_core_robot_status() -> None:
    """Every field of :class:`RobotStatus` is in the API's schema and JSON, enums as strings:
    a second, hand-copied status model would miss a field added to the core."""
    import dataclasses

    from bivla.bus import BusSettings
    from bivla.messages import ControlAction, Outcome, Phase, RobotMode, RobotStatus
    from services.gateway.app import create_app
    from services.gateway.models import ControlOut, StatusOut

    names = [f.name for f in dataclasses.fields(RobotStatus)]
    schemas = create_app(GatewaySettings(), BusSettings()).openapi()["components"]["schemas"]
    assert list(schemas["RobotStatus"]["properties"]) == names
    assert schemas["RobotStatus"]["properties"]["mode"] == {
        "$ref": "#/components/schemas/RobotMode"
    }
    assert schemas["RobotMode"]["enum"] == [m.value for m in RobotMode]
    status = RobotStatus(robot="omx0", mode=RobotMode.TELEOP, clock="lockstep", sim_time=1.5,
                         phase=Phase.MOVE, last_outcome=Outcome.SUCCESS, seed=3)  # fmt: skip
    reply = ControlOut(ok=True, action=ControlAction.STOP.value, status=status).model_dump(
        mode="json"
    )
    assert list(reply["status"]) == names
    assert (reply["status"]["mode"], reply["status"]["phase"]) == ("teleop", "move")
    assert (reply["status"]["last_outcome"], reply["status"]["seed"]) == ("success", 3)
    assert StatusOut.model_fields["robot"].annotation == RobotStatus | None
