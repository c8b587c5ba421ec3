"""Fixtures shared by every test: a real Zenoh router on loopback and client settings for it."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from loopback import free_port

from bivla.bus import BusSettings, embedded_router
from services.simulator import gl

# MUJOCO_GL before any test module imports mujoco: MuJoCo reads it once, at import, and a module
# that imports mujoco first (test_ctl_bilateral_sim) left every later render in that pytest
# process without a GL platform (`pytest tests/controller` aborted in test_frames).
gl.configure()


@pytest.fixture(autouse=True)
def _offline_caches(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    """Nothing reaches the network and no test touches the user's caches."""
    cache = tmp_path_factory.getbasetemp() / "caches"
    monkeypatch.setenv("HF_HOME", str(cache / "hf"))
    monkeypatch.setenv("TORCH_HOME", str(cache / "torch"))
    monkeypatch.setenv("BIVLA_POLICY_CACHE", str(cache / "policy"))  # shared by the session
    monkeypatch.setenv("BIVLA_EMBEDDING_CACHE", str(cache / "embeddings"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("TRANSFORMERS_OFFLINE", "1")


@pytest.fixture(scope="module")
def router_endpoint() -> Iterator[str]:
    """A real embedded Zenoh router (multicast off) on a loopback port, for one test module."""
    with embedded_router([f"tcp/127.0.0.1:{free_port()}"]) as listen:
        yield listen[0]


@pytest.fixture()
def bus(router_endpoint: str) -> BusSettings:
    """Client settings that reach the module's router."""
    return BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)


@pytest.fixture()
def bus_env(router_endpoint: str) -> dict[str, str]:
    """Environment for a subprocess that should join the module's router."""
    env = dict(os.environ)
    env.update({"BIVLA_ZENOH_MODE": "client", "BIVLA_ZENOH_CONNECT": router_endpoint})
    return env
