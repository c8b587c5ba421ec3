"""The gateway's tables stay bounded whatever the bus says: presence of unknown services and
frames of unknown cameras are dropped and counted (``GET /health``), and one service keeps at
most MAX_INSTANCES instances. Pure logic first, then over a real loopback network."""

from __future__ import annotations

import time

import httpx
import pytest
from gw_helpers import gateway, wait_until

from bivla import keys
from bivla.bus import BusSettings, Presence, open_session
from services.gateway.state import MAX_INSTANCES, FrameStore, ServiceTable, StoredFrame


def test_presence_of_an_unknown_service_is_dropped_and_counted() -> None:
    table = ServiceTable(("robot",))
    table.token("bogus", "bivla/alive/bogus/x", alive=True)
    table.token("bogus", "bivla/alive/bogus/x", alive=False)
    table.heartbeat("bogus", "x", stalled_s=0.0, state="ready")
    assert set(table.snapshot(3.0)) == {"robot"} and table.dropped == 3


def test_one_service_keeps_at_most_max_instances() -> None:
    table = ServiceTable(("policy",))
    for n in range(MAX_INSTANCES + 5):
        table.token("policy", f"bivla/alive/policy/p{n}", alive=True)
    assert table.snapshot(3.0)["policy"]["instances"] == MAX_INSTANCES and table.dropped == 5
    assert table.has_token("policy", "p0") and not table.has_token("policy", f"p{MAX_INSTANCES}")
    table.token("policy", "bivla/alive/policy/p0", alive=False)  # one leaves: room for one
    table.token("policy", f"bivla/alive/policy/p{MAX_INSTANCES}", alive=True)
    assert table.has_token("policy", f"p{MAX_INSTANCES}") and table.dropped == 5


def test_beyond_max_instances_the_oldest_heartbeat_is_forgotten() -> None:
    table = ServiceTable(("policy",))
    for n in range(MAX_INSTANCES + 1):
        table.heartbeat("policy", f"p{n}", stalled_s=0.0, state=f"s{n}")
        time.sleep(0.0001)  # distinct arrival times
    beats = table._services["policy"].heartbeats
    assert len(beats) == MAX_INSTANCES and "p0" not in beats and f"p{MAX_INSTANCES}" in beats
    assert table.snapshot(3.0)["policy"]["state"] == f"s{MAX_INSTANCES}"  # the freshest
    assert table.dropped == 0


def test_frames_of_an_unknown_camera_are_dropped_and_counted() -> None:
    store = FrameStore()
    store.put(StoredFrame("omx0", "bogus", b"x", 0.0))
    store.put(StoredFrame("omx0", "overhead", b"y", 0.0))
    assert store.get("omx0", "bogus") is None and store.dropped == 1
    assert store.get("omx0", "overhead").payload == b"y"


def dropped(url: str) -> dict | None:
    """``GET /health`` once it counts a dropped token, heartbeat and frame."""
    health = httpx.get(f"{url}/health", timeout=5).json()
    return health if health["dropped_presence"] >= 2 and health["dropped_frames"] >= 1 else None


@pytest.mark.network
def test_health_counts_what_the_tables_dropped(router_endpoint: str) -> None:
    bus = BusSettings(connect=[router_endpoint], connect_timeout_ms=3000)
    with gateway(bus) as url, open_session(bus) as session:
        with Presence(session, "bogus", period=0.1):
            session.put(f"{keys.ROOT}/omx0/camera/bogus", b"not even a frame")
            health = wait_until(lambda: dropped(url), timeout=10, what="the drops counted")
            status = httpx.get(f"{url}/status", timeout=10).json()
    assert health["status"] == "ok"
    assert "bogus" not in status["services"]
    assert set(status["services"]) == {"robot", "policy", "language", "recorder", "gateway"}
