"""Helpers of the gateway tests: an in-process gateway, service subprocesses, fake robot and
language services on the bus, and an SSE reader."""

from __future__ import annotations

import contextlib
import json
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import httpx
import numpy as np

from bivla import keys
from bivla.bus import BusSettings, Presence, RequestError, Service, open_session
from bivla.messages import (
    ControlAction,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    RobotMode,
    RobotStatus,
)
from services.gateway.settings import GatewaySettings


def free_tcp_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def gateway(bus: BusSettings, **overrides: Any) -> Iterator[str]:
    """Run the gateway app with uvicorn on a thread; yields its base URL."""
    import uvicorn

    from services.gateway.app import create_app

    settings = GatewaySettings(port=free_tcp_port(), **overrides)
    app = create_app(settings, bus)
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=settings.port,
        log_level="warning",
        timeout_graceful_shutdown=0.5,
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{settings.port}"
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the gateway did not start")
        time.sleep(0.05)
    try:
        yield url
    finally:
        app.state.context.stopping.set()
        server.should_exit = True
        thread.join(10)


def wait_until(check: Callable[[], Any], timeout: float = 30.0, what: str = "condition") -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.05)
    raise TimeoutError(f"{what} not met within {timeout} s")


def wait_alive(url: str, service: str, timeout: float = 60.0) -> None:
    """Wait until the gateway at ``url`` reports ``service`` alive."""

    def alive() -> bool:
        return httpx.get(f"{url}/status", timeout=5).json()["services"][service]["alive"]

    wait_until(alive, timeout, f"{service} alive")


def start(args: list[str], env: dict[str, str], module: str = "bivla.cli.main") -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", module, *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(process: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 5.0) -> float:
    """Send ``sig``, wait; returns how long the exit took (s)."""
    begin = time.monotonic()
    if process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return time.monotonic() - begin


@dataclass
class SseReader:
    """Reads ``/events`` on a thread into ``events`` (``(name, data, received_at)``)."""

    url: str
    events: list[tuple[str, dict[str, Any], float]] = field(default_factory=list)
    connected: threading.Event = field(default_factory=threading.Event)

    def __post_init__(self) -> None:
        self.error: Exception | None = None
        self._reply: httpx.Response | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        if not self.connected.wait(10):
            raise TimeoutError("SSE stream did not connect")

    def _run(self) -> None:
        try:
            self._read()
        except httpx.HTTPError as exc:  # the gateway went away, or close() cut the stream
            self.error = exc

    def _read(self) -> None:
        timeout = httpx.Timeout(5, read=None)
        with httpx.Client(timeout=timeout) as client, client.stream("GET", self.url) as reply:
            self._reply = reply
            name = None
            for line in reply.iter_lines():
                self.connected.set()
                if line.startswith("event: "):
                    name = line[7:]
                elif line.startswith("data: ") and name is not None:
                    self.events.append((name, json.loads(line[6:]), time.time()))

    def named(self, name: str) -> list[dict[str, Any]]:
        return [data for kind, data, _ in self.events if kind == name]

    def close(self) -> None:
        """Hang up (shut the socket down: closing the response from another thread does not
        interrupt a blocked read) and wait for the reader thread."""
        if self._reply is not None:
            sock = self._reply.extensions["network_stream"].get_extra_info("socket")
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
        self._thread.join(5)


def _status(robot: str, mode: RobotMode = RobotMode.HOLD) -> RobotStatus:
    return RobotStatus(
        robot=robot,
        mode=mode,
        clock="lockstep",
        sim_time=0.0,
        task="two-target",
        condition="up",
        seed=0,
    )


class _Beating:
    """A :class:`Presence` whose heartbeat reports progress, like a healthy service's."""

    def __init__(self, session, service: str, instance: str | None = None) -> None:
        self._presence = Presence(session, service, instance)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            self._presence.beat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self._presence.close()


class FakeRobot:
    """A robot's control queryables and liveliness token, answering from a tiny state."""

    def __init__(self, session, robot: str = keys.DEFAULT_ROBOT) -> None:
        self.robot = robot
        self.requests: list[tuple[ControlAction, ControlRequest]] = []
        self.mode = RobotMode.HOLD
        self._service = Service(session, keys.control_all(robot), ControlRequest, self._handle)
        self._presence = _Beating(session, "robot", robot)

    def _handle(self, request: ControlRequest, key: str) -> ControlReply:
        action = ControlAction(keys.action_of_control_key(key))
        self.requests.append((action, request))
        if action is ControlAction.ESTOP:
            self.mode = RobotMode.FAULT
        elif action is ControlAction.CLEAR_FAULT and self.mode is RobotMode.FAULT:
            self.mode = RobotMode.HOLD
        elif action in (ControlAction.STOP, ControlAction.CLEAR_FAULT):
            error = "no episode is running" if action is ControlAction.STOP else "not in fault"
            return ControlReply(
                ok=False, action=action, status=_status(self.robot, self.mode), error=error
            )
        return ControlReply(ok=True, action=action, status=_status(self.robot, self.mode))

    def mutations(self) -> list[ControlAction]:
        return [a for a, _ in self.requests if a is not ControlAction.STATUS]

    def close(self) -> None:
        self._presence.close()
        self._service.close()


class FakeLanguage:
    """``bivla/language/embed`` answering 8-d unit vectors as encoder ``fake``."""

    def __init__(self, session) -> None:
        self.texts: list[str] = []
        self._service = Service(session, keys.LANGUAGE_EMBED, EmbedRequest, self._handle)
        self._presence = _Beating(session, "language")

    def _handle(self, request: EmbedRequest, key: str) -> EmbedReply:
        if any(len(t) > 150 for t in request.texts):
            raise RequestError("text longer than 150 characters")
        self.texts.extend(request.texts)
        vectors = np.zeros((len(request.texts), 8), np.float32)
        vectors[:, 0] = 1.0
        return EmbedReply(vectors=vectors, encoder="fake", dim=8)

    def close(self) -> None:
        self._presence.close()
        self._service.close()


@contextlib.contextmanager
def fakes(
    bus: BusSettings, language: bool = True, robot: bool = True
) -> Iterator[tuple[FakeRobot | None, FakeLanguage | None]]:
    """A fake robot and/or language service on a session of their own."""
    with open_session(bus) as session, contextlib.ExitStack() as stack:
        fake_robot = FakeRobot(session) if robot else None
        fake_language = FakeLanguage(session) if language else None
        for fake in (fake_robot, fake_language):
            if fake is not None:
                stack.callback(fake.close)
        yield fake_robot, fake_language
