"""The gateway as its own process: ``python -m services.gateway`` and ``bivla gateway``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import httpx
import pytest
from gw_helpers import SseReader, free_tcp_port, start, stop, wait_until

pytestmark = [pytest.mark.network, pytest.mark.slow]


def test_help_documents_the_settings() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "gateway", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for word in ("BIVLA_GATEWAY_", "TOKEN", "127.0.0.1", "/docs"):
        assert word in out


@pytest.mark.parametrize(
    ("how", "sig"),
    [("module", signal.SIGTERM), ("cli", signal.SIGINT)],
    ids=["module-TERM", "cli-INT"],
)
def test_exits_within_2_s_with_an_open_event_stream(router_endpoint, how: str, sig: int) -> None:
    port = free_tcp_port()
    env = dict(
        os.environ,
        BIVLA_ZENOH_CONNECT=router_endpoint,
        BIVLA_ZENOH_MODE="client",
        BIVLA_GATEWAY_PORT=str(port),
        BIVLA_GATEWAY_TOKEN="t0ken",
    )
    process = (
        start([], env, module="services.gateway") if how == "module" else start(["gateway"], env)
    )
    url = f"http://127.0.0.1:{port}"

    def up() -> bool:
        try:
            return httpx.get(f"{url}/health", timeout=1).json()["zenoh"]
        except httpx.HTTPError:
            return process.poll() is not None

    try:
        wait_until(up, 30, "the gateway to serve")
        assert process.poll() is None, process.stderr.read()
        assert httpx.post(f"{url}/estop", timeout=5).status_code == 401  # token from env
        reader = SseReader(f"{url}/events")
        wait_until(lambda: httpx.get(f"{url}/health", timeout=2).json()["sse_clients"], 5)
    finally:
        took = stop(process, sig)
    reader.close()
    stderr = process.stderr.read()
    assert process.returncode == 0, stderr
    assert took < 2.0, f"took {took:.2f} s to exit"
    assert "Traceback" not in stderr, stderr
