"""Every service exits within 2 s of SIGTERM or SIGINT, busy or idle, and during start-up.

Each service runs as a real process (``python -m services.<name>``) on a loopback router; a
client thread keeps it busy where that is cheap (chunk queries to the policy, an episode stream
to the recorder, embed queries to the language service, status queries to the robot during a
teleop episode, HTTP to the gateway).
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from processes import Load, ServiceProcess, client_env, wait_for_line, wait_for_token

from bivla import keys
from bivla.bus import BusSettings, open_session, request
from bivla.codec import encode
from bivla.errors import BivlaError
from bivla.messages import (
    ActionChunk,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    Empty,
    RecorderStatus,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]
EXIT_S = 2.0
POLICY_HELPERS = Path(__file__).resolve().parents[1] / "policy"
RESET_START = (
    ("reset", {"task": "two-target", "condition": "up", "seed": 4}),
    ("start", {"mode": "teleop"}),
)
SIGNALS = [pytest.param(signal.SIGTERM, id="TERM"), pytest.param(signal.SIGINT, id="INT")]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sys.path.insert(0, str(POLICY_HELPERS))
    from policy_helpers import trained_tiny_checkpoint

    return trained_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


def _chunk_query() -> Callable[[object], object]:
    sys.path.insert(0, str(POLICY_HELPERS))
    from policy_helpers import fake_embeddings, observation

    good = observation(fake_embeddings(["put ball upward"])["put ball upward"], "fake")
    return lambda session: request(session, keys.POLICY_CHUNK, good, ActionChunk, timeout=5)


def _assert_quick_clean_exit(service: ServiceProcess, took: float) -> None:
    text = service.text()
    assert service.process.returncode == 0, text
    assert took < EXIT_S, f"took {took:.2f} s to exit:\n{text}"
    assert "Traceback" not in text, text


def _busy_exit(
    bus: BusSettings,
    service: ServiceProcess,
    name: str,
    call: Callable[[object], object],
    sig: int,
    ready_s: float = 60.0,
) -> float:
    """Wait for ``name``'s token, load it with ``call(session)``, signal it; returns the exit
    time (s) after checking the load reached it."""
    try:
        with open_session(bus) as session:
            wait_for_token(session, name, ready_s, service)
            load = Load(lambda: call(session))
            try:
                load.wait_ok(3, 30)
                took = service.exit_after(sig)
            finally:
                load.close()
    finally:
        service.kill()
    _assert_quick_clean_exit(service, took)
    print(f"\n{name}: exit {took:.2f} s after {signal.Signals(sig).name} ({load.ok} calls)")
    return took


@pytest.mark.parametrize("sig", SIGNALS)
def test_a_busy_policy_server_exits_within_2_s(checkpoint, bus, router_endpoint, tmp_path, sig):
    server = ServiceProcess(
        "services.policy",
        ["--checkpoint", str(checkpoint), "--runtime", "torch"],
        client_env(router_endpoint),
        tmp_path / "policy.log",
    )
    _busy_exit(bus, server, "policy", _chunk_query(), sig)


def test_a_busy_policy_server_on_the_default_runtime_exits_within_2_s(
    checkpoint, bus, router_endpoint, tmp_path
):
    server = ServiceProcess(
        "services.policy",
        ["--checkpoint", str(checkpoint)],
        client_env(router_endpoint),
        tmp_path / "policy.log",
    )
    _busy_exit(bus, server, "policy", _chunk_query(), signal.SIGTERM, ready_s=120)


@pytest.mark.parametrize("sig", SIGNALS)
def test_a_policy_server_signalled_while_loading_exits_within_2_s(
    checkpoint, router_endpoint, tmp_path, sig
):
    """A fresh export cache: the signal comes while the checkpoint is being loaded and
    exported (seconds), before the server is ready."""
    env = client_env(router_endpoint, BIVLA_POLICY_CACHE=str(tmp_path / "cache"))
    server = ServiceProcess(
        "services.policy", ["--checkpoint", str(checkpoint)], env, tmp_path / "policy.log"
    )
    try:
        wait_for_line(server, "loading checkpoint", 60)
        took = server.exit_after(sig)
    finally:
        server.kill()
    _assert_quick_clean_exit(server, took)
    assert "after warm-up" not in server.text() and "stopped during start-up" in server.text()
    print(f"\npolicy while loading: exit {took:.2f} s after {signal.Signals(sig).name}")


def _recorder_stream(session) -> None:
    """One short synthetic episode (events, 1 kHz joints, frames), published at full speed."""
    from rec_synthetic import episode_stream

    _recorder_stream.count = getattr(_recorder_stream, "count", 0) + 1
    for key, message in episode_stream(f"busy{_recorder_stream.count}", 0, 200):
        session.put(key, encode(message))
    request(session, keys.RECORDER_STATUS, Empty(), RecorderStatus, timeout=2)


@pytest.mark.parametrize("sig", SIGNALS)
def test_a_recording_recorder_exits_within_2_s(bus, router_endpoint, tmp_path, sig):
    env = client_env(router_endpoint, BIVLA_RECORDER_ROOT=str(tmp_path / "rec"))
    recorder = ServiceProcess("services.recorder", [], env, tmp_path / "recorder.log")
    _busy_exit(bus, recorder, "recorder", _recorder_stream, sig)


def _embed(session) -> None:
    request(session, keys.LANGUAGE_EMBED, EmbedRequest(texts=["put ball up"]), EmbedReply, 5)


@pytest.mark.parametrize("sig", SIGNALS)
def test_a_busy_language_service_exits_within_2_s(bus, router_endpoint, tmp_path, sig):
    service = ServiceProcess(
        "services.language", [], client_env(router_endpoint), tmp_path / "language.log"
    )
    _busy_exit(bus, service, "language", _embed, sig)


def _robot_status(session) -> None:
    reply = request(session, keys.control("status"), ControlRequest(), ControlReply, timeout=5)
    if not reply.ok:
        raise BivlaError(reply.error)


@pytest.mark.parametrize(
    ("clock", "sig"),
    [("lockstep", signal.SIGTERM), ("lockstep", signal.SIGINT), ("realtime", signal.SIGTERM)],
    ids=["lockstep-TERM", "lockstep-INT", "realtime-TERM"],
)
def test_a_robot_in_a_teleop_episode_exits_within_2_s(bus, router_endpoint, tmp_path, clock, sig):
    robot = ServiceProcess(
        "services.controller", ["--clock", clock], client_env(router_endpoint),
        tmp_path / "robot.log",
    )  # fmt: skip

    def control_then_status(session) -> None:
        if not getattr(control_then_status, "started", False):
            for action, fields in RESET_START:
                reply = request(session, keys.control(action), ControlRequest(**fields),
                                ControlReply, timeout=15)  # fmt: skip
                assert reply.ok, reply.error
            control_then_status.started = True
        _robot_status(session)

    _busy_exit(bus, robot, "robot", control_then_status, sig)


@pytest.mark.parametrize("sig", SIGNALS)
def test_a_busy_gateway_exits_within_2_s(bus, router_endpoint, tmp_path, sig):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "gateway"))
    from gw_helpers import free_tcp_port

    port = free_tcp_port()
    env = client_env(router_endpoint, BIVLA_GATEWAY_PORT=str(port))
    gateway = ServiceProcess("services.gateway", [], env, tmp_path / "gateway.log")

    def health(session) -> None:
        try:
            httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).raise_for_status()
        except httpx.HTTPError as exc:
            raise BivlaError(f"gateway: {exc}") from None

    _busy_exit(bus, gateway, "gateway", health, sig)
