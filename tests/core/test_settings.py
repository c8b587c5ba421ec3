"""Bus settings: typed, read from env, errors name the variable and the value."""

from __future__ import annotations

import pytest

from bivla.bus import BusSettings, router_settings
from bivla.errors import ConfigError
from bivla.settings import load_settings


def test_defaults_are_a_client_of_the_local_router_without_multicast() -> None:
    entries = BusSettings().config_entries()
    assert entries["mode"] == "client"
    assert entries["connect/endpoints"] == ["tcp/127.0.0.1:7447"]
    assert entries["scouting/multicast/enabled"] is False


def test_env_lists_may_be_comma_separated(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BIVLA_ZENOH_CONNECT", "tcp/10.0.0.1:7447, tcp/10.0.0.2:7447")
    monkeypatch.setenv("BIVLA_ZENOH_MODE", "peer")
    settings = load_settings(BusSettings)
    assert settings.connect == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]
    assert settings.mode == "peer"


def test_flags_override_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BIVLA_ZENOH_MODE", "peer")
    assert load_settings(BusSettings, mode="client", connect=None).mode == "client"


@pytest.mark.parametrize(
    "var, value, words",
    [
        ("BIVLA_ZENOH_MODE", "server", "BIVLA_ZENOH_MODE='server'"),
        ("BIVLA_ZENOH_CONNECT", "127.0.0.1:7447", "not a Zenoh endpoint"),
        ("BIVLA_ZENOH_CONNECT_TIMEOUT_MS", "-5", "BIVLA_ZENOH_CONNECT_TIMEOUT_MS"),
    ],
)
def test_bad_values_name_the_variable(monkeypatch, var, value, words) -> None:
    monkeypatch.setenv(var, value)
    with pytest.raises(ConfigError, match=words):
        load_settings(BusSettings)


def test_router_settings_listen_and_never_scout() -> None:
    entries = router_settings(["tcp/127.0.0.1:9999"]).config_entries()
    assert entries["mode"] == "router"
    assert entries["listen/endpoints"] == ["tcp/127.0.0.1:9999"]
    assert entries["scouting/multicast/enabled"] is False
