"""Services as real processes for the tests: start, wait for their token, load them from a
client thread, signal them and time the exit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bivla.errors import BivlaError


class ServiceProcess:
    """``python -m <module> <args>`` with its output in ``log_path`` (read by :meth:`text`)."""

    def __init__(self, module: str, args: list[str], env: dict[str, str], log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "w")  # noqa: SIM115 (closed in wait())
        self.process = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C of the test run does not reach it
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def text(self) -> str:
        return self.log_path.read_text()

    def alive(self) -> bool:
        return self.process.poll() is None

    def exit_after(self, sig: int, timeout: float = 10.0) -> float:
        """Send ``sig``, wait for the exit (SIGKILL after ``timeout`` s); returns the seconds
        from the signal to the exit."""
        begin = time.monotonic()
        self.process.send_signal(sig)
        self.wait(timeout)
        return time.monotonic() - begin

    def wait(self, timeout: float = 10.0) -> int:
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._log.close()
        return self.process.returncode

    def kill(self) -> None:
        """SIGKILL if still running (for ``finally`` blocks)."""
        if self.alive():
            self.process.send_signal(signal.SIGKILL)
        self.wait()


def wait_for_token(session, service: str, timeout: float, process: ServiceProcess) -> None:
    """Wait until ``bivla/alive/<service>/**`` is up.

    Raises:
        AssertionError: ``process`` exited first or ``timeout`` s passed (its log attached).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not process.alive():
            raise AssertionError(f"{service} exited with {process.process.returncode}:\n"
                                 f"{process.text()}")  # fmt: skip
        replies = session.liveliness().get(f"bivla/alive/{service}/**", timeout=0.5)
        if any(r.ok is not None for r in replies):
            return
        time.sleep(0.1)
    raise AssertionError(f"no {service} token within {timeout} s:\n{process.text()}")


def wait_for_line(process: ServiceProcess, text: str, timeout: float) -> None:
    """Wait until the process's log holds ``text``."""
    deadline = time.monotonic() + timeout
    while text not in process.text():
        if time.monotonic() > deadline or not process.alive():
            raise AssertionError(f"{text!r} never logged:\n{process.text()}")
        time.sleep(0.05)


class Load:
    """Calls ``call()`` back to back on a thread until closed; counts the calls that returned
    (``ok``) and those that raised a :class:`~bivla.errors.BivlaError` (``failed``)."""

    def __init__(self, call: Callable[[], object]) -> None:
        self.ok = 0
        self.failed = 0
        self._call = call
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="load", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._call()
            except BivlaError:
                self.failed += 1
                time.sleep(0.01)
            else:
                self.ok += 1

    def wait_ok(self, count: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while self.ok < count:
            if time.monotonic() > deadline:
                raise AssertionError(f"{self.ok} calls of {count} succeeded in {timeout} s "
                                     f"({self.failed} failed)")  # fmt: skip
            time.sleep(0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def client_env(endpoint: str, **extra: str) -> dict[str, str]:
    """The test's environment plus a client session to the router at ``endpoint``."""
    return dict(os.environ, BIVLA_ZENOH_MODE="client", BIVLA_ZENOH_CONNECT=endpoint, **extra)
