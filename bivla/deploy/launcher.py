"""``bivla up``: run the topology as local processes with prefixed logs.

Starts the services in order, waits until every service's liveliness token is up, then
watches them: a service that dies is reported with its exit code and last log lines (the others
keep running, as they would under docker compose). Ctrl-C / SIGTERM stops every process, in
reverse order, SIGINT first and SIGKILL after a grace period: no orphans.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TextIO

from bivla.deploy.topology import ServiceSpec
from bivla.errors import BivlaError

_PR_SET_PDEATHSIG = 1


class LaunchError(BivlaError):
    """A service did not come up."""


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the launcher dies, so no service outlives it."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass
class Running:
    """A started service: its process and the tail of its output."""

    spec: ServiceSpec
    process: subprocess.Popen
    tail: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=20))
    reported: bool = False


class Launcher:
    """Starts and supervises the services of a topology.

    Args:
        services: the topology (start order).
        env: base environment of every process (bus settings included).
        out: where prefixed log lines go.
        is_up: ``is_up(service_name) -> bool``: the liveliness check (a Zenoh query).
    """

    def __init__(
        self,
        services: Sequence[ServiceSpec],
        env: dict[str, str],
        out: TextIO,
        is_up: Callable[[str], bool],
    ) -> None:
        self.services = list(services)
        self.env = env
        self.out = out
        self.is_up = is_up
        self.running: dict[str, Running] = {}
        self._lock = threading.Lock()

    def start(self, spec: ServiceSpec) -> Running:
        command = [sys.executable, "-u", "-m", spec.module, *spec.args]
        process = subprocess.Popen(
            command,
            env={**self.env, **spec.env},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        running = Running(spec, process)
        self.running[spec.name] = running
        threading.Thread(target=self._pump, args=(running,), daemon=True).start()
        return running

    def _pump(self, running: Running) -> None:
        width = max(len(s.name) for s in self.services)
        for line in running.process.stdout:  # type: ignore[union-attr]
            running.tail.append(line.rstrip())
            self.say(f"{running.spec.name:<{width}} | {line.rstrip()}")

    def say(self, line: str) -> None:
        with self._lock:
            print(line, file=self.out, flush=True)

    def up(self, timeout: float = 120.0) -> None:
        """Start every service not started yet and wait for every token.

        Raises:
            LaunchError: a service exited, or a token did not appear within ``timeout`` s.
        """
        for spec in self.services:
            if spec.name not in self.running:
                self.start(spec)
        deadline = time.monotonic() + timeout
        waiting = [s.name for s in self.services if s.declares_token]
        while waiting:
            self._check_deaths(raise_error=True)
            waiting = [name for name in waiting if not self.is_up(name)]
            if waiting and time.monotonic() > deadline:
                raise LaunchError(f"not up after {timeout:g} s: {', '.join(waiting)}")
            time.sleep(0.2)

    def dead(self) -> list[Running]:
        return [r for r in self.running.values() if r.process.poll() is not None]

    def _check_deaths(self, raise_error: bool = False) -> None:
        for running in self.dead():
            if running.reported:
                continue
            running.reported = True
            last = "\n    ".join(list(running.tail)[-5:]) or "(no output)"
            message = (
                f"service {running.spec.name} exited with code "
                f"{running.process.returncode}; last lines:\n    {last}"
            )
            if raise_error:
                raise LaunchError(message)
            self.say(f"bivla up: {message}")

    def watch(self, stop: threading.Event) -> None:
        """Report deaths until ``stop`` is set."""
        while not stop.wait(0.2):
            self._check_deaths()

    def down(self, grace: float = 4.0) -> None:
        """Stop every process, newest first: SIGINT, then SIGKILL after ``grace`` s."""
        for running in reversed(list(self.running.values())):
            if running.process.poll() is None:
                running.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for running in reversed(list(self.running.values())):
            remaining = max(0.0, deadline - time.monotonic())
            try:
                running.process.wait(remaining)
            except subprocess.TimeoutExpired:
                self.say(f"bivla up: {running.spec.name} ignored SIGINT; killing it")
                os.killpg(running.process.pid, signal.SIGKILL)
                running.process.wait()


@contextlib.contextmanager
def running(launcher: Launcher, endpoint: str, timeout: float) -> Iterator[object]:
    """Start the router (the first service), then the others; yield a session on the router
    once every token is up; stop everything on the way out, whatever happened."""
    from bivla.bus import BusSettings, live_services, open_session

    try:
        launcher.start(launcher.services[0])
        with open_session(BusSettings(connect=[endpoint], connect_timeout_ms=10_000)) as session:
            launcher.is_up = lambda name: name in live_services(session)
            launcher.up(timeout)
            yield session
    finally:
        launcher.down()
