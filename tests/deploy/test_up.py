"""`bivla up`: every service as a local process, HTTP in, outcome out, clean stop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from loopback import free_port

pytestmark = [pytest.mark.network, pytest.mark.slow]
SERVICES = ("router", "language", "policy", "robot", "recorder", "gateway")


def _calm_tiny_bi_act(out: Path) -> Path:
    """A tiny trained Bi-ACT whose chunks stay at the start pose: its action statistics are
    replaced (mean = the tasks' home pose at rest, tiny spread), so the robot never faults and
    holds still in ``autonomous`` while the policy lives."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "policy"))
    from policy_helpers import trained_tiny_checkpoint

    from services.simulator.tasks import HOME

    checkpoint = trained_tiny_checkpoint(out, variant="bi-act")
    stats_file = checkpoint / "stats.json"
    stats = json.loads(stats_file.read_text())
    stats["action"] = {"mean": [*map(float, HOME), *[0.0] * 10], "std": [1e-4] * 15}
    stats_file.write_text(json.dumps(stats))
    return checkpoint


def ours(port: int) -> dict[str, int]:
    """service -> pid of the processes whose environment points at our router."""
    found = {}
    marker = f"BIVLA_ZENOH_CONNECT=tcp/127.0.0.1:{port}".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if marker in environ.split(b"\0") and "-m" in command:
            module = command.split("-m ", 1)[1].split()[0]
            name = {"services.controller": "robot", "bivla.cli.main": "router"}.get(
                module, module.removeprefix("services.")
            )
            found[name] = int(entry.name)
    return found


def get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.loads(response.read())


def post(url: str, body: dict) -> dict:
    request = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


def wait(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_up_serves_http_survives_a_dead_policy_and_stops_cleanly(tmp_path: Path) -> None:
    checkpoint = _calm_tiny_bi_act(tmp_path / "tiny")
    port, http = free_port(range(27500, 27600)), free_port(range(28080, 28180))
    up = subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", "up", "--checkpoint", str(checkpoint),
         "--port", str(port), "--gateway-port", str(http), "--clock", "lockstep",
         "--data", str(tmp_path / "data")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ),
    )  # fmt: skip
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(up.stdout), daemon=True).start()
    base = f"http://127.0.0.1:{http}"
    try:
        wait(lambda: any("all services are up" in x for x in lines), 240, "bivla up")
        assert set(ours(port)) == set(SERVICES)
        said = post(f"{base}/instructions", {"text": "put ball upward", "robot": "omx0"})
        assert said["encoder"] == "minilm"
        post(
            f"{base}/episodes",
            # The calm policy never finishes the task: a short limit ends it in a timeout.
            {"task": "two-target", "condition": "up", "seed": 0, "mode": "autonomous",
             "time_limit": 3.0},
        )  # fmt: skip
        status = wait(
            lambda: (s := get(f"{base}/status"))["robot"]["last_outcome"] and s,
            240,
            "an episode outcome",
        )
        assert status["robot"]["last_outcome"] == "timeout", status["robot"]
        assert status["robot"]["policy_model"].startswith("tiny-")
        os.kill(ours(port)["policy"], signal.SIGKILL)
        wait(
            lambda: not get(f"{base}/status")["services"]["policy"]["alive"],
            30,
            "the gateway to see the policy down",
        )
        wait(lambda: any("service policy exited" in x for x in lines), 10, "the report")
        assert get(f"{base}/status")["robot"]["mode"] == "hold"
    finally:
        up.send_signal(signal.SIGINT)
        start = time.monotonic()
        up.wait(30)
        took = time.monotonic() - start
    assert up.returncode == 0, "".join(lines[-30:])
    assert took < 5.0, f"bivla up took {took:.1f} s to stop"
    assert ours(port) == {}, "orphans left behind"
