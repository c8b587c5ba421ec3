"""``bivla bench gateway``: the gateway under a bounded HTTP load, measured from outside.

Starts an embedded router, the robot (lockstep), the language service and the gateway as
separate processes; a second process (``python -m services.gateway.bench load``) sends a fixed
number of requests with a few concurrent clients, for ``GET /status`` and then
``POST /instructions``, and reports requests/s and latency percentiles; then this process
listens to ``/events`` while teleoperated episodes run and reports how long an event takes
from the robot (``Event.wall_time``) to the SSE client (median, p99). Prints one JSON document.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

SERVICES = ("robot", "language", "gateway")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "gateway",
        help="gateway: req/s and p99 of /status and /instructions, SSE delay",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--requests", type=int, default=2000, help="GET /status requests")
    parser.add_argument("--instructions", type=int, default=400, help="POST /instructions")
    parser.add_argument("--concurrency", type=int, default=4, help="concurrent HTTP clients")
    parser.add_argument("--episodes", type=int, default=2, help="episodes for the SSE delay")
    parser.add_argument("--port", type=int, default=27800, help="loopback port of the router")
    parser.add_argument("--http-port", type=int, default=18480, help="port of the gateway")
    parser.add_argument("--json", action="store_true", help="print JSON only (no progress)")
    parser.set_defaults(func=run)


def summary(latencies_s: list[float], wall_s: float, errors: int) -> dict[str, Any]:
    """Requests/s and latency percentiles (ms) of one load run."""
    ms = np.asarray(latencies_s) * 1e3
    return {
        "requests": len(ms),
        "errors": errors,
        "rps": round(len(ms) / wall_s, 1),
        "p50_ms": round(float(np.percentile(ms, 50)), 2),
        "p99_ms": round(float(np.percentile(ms, 99)), 2),
        "max_ms": round(float(ms.max()), 2),
    }


async def _load(url: str, method: str, body: Any, total: int, concurrency: int) -> dict:
    import httpx

    latencies: list[float] = []
    errors = 0
    remaining = iter(range(total))

    async def worker(client: httpx.AsyncClient) -> None:
        nonlocal errors
        for _ in remaining:
            begin = time.perf_counter()
            reply = await client.request(method, url, json=body)
            latencies.append(time.perf_counter() - begin)
            errors += reply.status_code >= 400

    limits = httpx.Limits(max_connections=concurrency)
    async with httpx.AsyncClient(timeout=30, limits=limits) as client:
        begin = time.perf_counter()
        await asyncio.gather(*(worker(client) for _ in range(concurrency)))
        wall = time.perf_counter() - begin
    return summary(latencies, wall, errors)


def _spawn(
    args: list[str], env: dict[str, str], module: str = "bivla.cli.main"
) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", module, *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _interrupt(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()


def _wait_ready(url: str, timeout: float = 180.0) -> None:
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            services = httpx.get(f"{url}/status", timeout=2).json()["services"]
            if all(services[name]["alive"] for name in SERVICES):
                return
        except (httpx.HTTPError, KeyError, ValueError):
            pass
        time.sleep(0.5)
    raise TimeoutError(f"robot, language and gateway not all up within {timeout} s")


def _load_process(url: str, method: str, body: Any, total: int, concurrency: int) -> dict:
    """Run the load from a second process and return its JSON."""
    args = [
        "load",
        "--url",
        url,
        "--method",
        method,
        "--total",
        str(total),
        "--concurrency",
        str(concurrency),
        "--body",
        json.dumps(body),
    ]
    out = subprocess.run(
        [sys.executable, "-m", "services.gateway.bench", *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    return json.loads(out.stdout)


class _EventClock:
    """Reads an SSE stream (on a thread) and keeps each event's delay robot -> here, s."""

    def __init__(self, reply) -> None:
        self.delays: list[float] = []
        self.ended = threading.Semaphore(0)
        self._thread = threading.Thread(target=self._run, args=(reply,), daemon=True)
        self._thread.start()

    def _run(self, reply) -> None:
        import httpx

        try:
            self._read(reply)
        except httpx.HTTPError:
            return  # the stream was closed under us at the end

    def _read(self, reply) -> None:
        name = None
        for line in reply.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                self.delays.append(time.time() - json.loads(line[6:])["wall_time"])
                if name == "episode_ended":
                    self.ended.release()


def _sse_delays(url: str, episodes: int) -> dict[str, Any]:
    """Run teleop episodes while listening to /events; delay robot -> SSE client, ms."""
    import httpx

    timeout = httpx.Timeout(10, read=None)
    with httpx.Client(timeout=timeout) as client, client.stream("GET", f"{url}/events") as reply:
        clock = _EventClock(reply)
        time.sleep(0.5)
        for seed in range(episodes):
            body = {"task": "two-target", "condition": "up", "seed": seed}
            httpx.post(f"{url}/episodes", json=body, timeout=30).raise_for_status()
            if not clock.ended.acquire(timeout=120):
                raise TimeoutError("no episode_ended event within 120 s")
    ms = np.asarray(clock.delays) * 1e3
    return {
        "events": len(ms),
        "median_ms": round(float(np.median(ms)), 2),
        "p99_ms": round(float(np.percentile(ms, 99)), 2),
    }


def _start_router(port: int):
    from bivla.bus import run_router

    endpoint = f"tcp/127.0.0.1:{port}"
    stop, ready = threading.Event(), threading.Event()
    router = threading.Thread(target=run_router, args=(stop, [endpoint], ready), daemon=True)
    router.start()
    if not ready.wait(10):
        raise RuntimeError(f"router did not start on {endpoint}")
    return endpoint, stop, router


def _measure(url: str, args: argparse.Namespace) -> dict[str, Any]:
    note = (lambda text: None) if args.json else (lambda text: print(text, file=sys.stderr))
    note("warming up")
    _load_process(f"{url}/status", "GET", None, 50, 1)
    note(f"GET /status x{args.requests}")
    status = _load_process(f"{url}/status", "GET", None, args.requests, args.concurrency)
    note(f"POST /instructions x{args.instructions}")
    body = {"text": "put ball upward"}
    instr = _load_process(f"{url}/instructions", "POST", body, args.instructions, args.concurrency)
    note(f"SSE delay over {args.episodes} episodes")
    return {
        "get_status": status,
        "post_instructions": instr,
        "sse_event_delay": _sse_delays(url, args.episodes),
    }


def run(args: argparse.Namespace) -> int:
    endpoint, stop, router = _start_router(args.port)
    env = dict(
        os.environ,
        BIVLA_ZENOH_CONNECT=endpoint,
        BIVLA_ZENOH_MODE="client",
        BIVLA_GATEWAY_PORT=str(args.http_port),
        HF_HUB_OFFLINE="1",
    )
    processes = [
        _spawn(["robot", "--clock", "lockstep"], env),
        _spawn([], env, "services.language"),
        _spawn(["gateway"], env),
    ]
    url = f"http://127.0.0.1:{args.http_port}"
    try:
        _wait_ready(url)
        figures = _measure(url, args)
    finally:
        for process in reversed(processes):
            _interrupt(process)
        stop.set()
        router.join(10)  # a router thread killed at interpreter exit aborts the process
    result = {"cpus": os.cpu_count(), "concurrency": args.concurrency, **figures}
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m services.gateway.bench load ...``: the load generator (second process)."""
    parser = argparse.ArgumentParser(prog="python -m services.gateway.bench")
    parser.add_argument("mode", choices=("load",))
    parser.add_argument("--url", required=True)
    parser.add_argument("--method", default="GET")
    parser.add_argument("--total", type=int, default=1000)
    parser.add_argument("--concurrency", type=int, default=4)
    parser.add_argument("--body", default="null", help="JSON body")
    args = parser.parse_args(argv)
    body = json.loads(args.body)
    result = asyncio.run(_load(args.url, args.method, body, args.total, args.concurrency))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
