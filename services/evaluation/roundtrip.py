"""``bivla bench chunk``: the chunk round trip of ``bivla/policy/chunk``, part by part.

On one real observation (the robot's own frames and state after a reset of ``--task``), for
each runtime in one run:

* the parts, each timed alone in this process (medians, ms): ``encode_observation`` (the robot
  sends), ``decode_observation`` (the server's decode and validation), ``jpeg_decode`` (both
  cameras), ``preprocess`` (resize, scale, normalise), ``model`` (the runtime's forward pass),
  ``encode_chunk`` (the reply), ``decode_chunk`` (the robot receives);
* ``round_trip_ms``: the whole query, timed as the robot's lockstep link does
  (``bivla.bus.request``), through a real embedded router to a real policy server process
  (``python -m services.policy --runtime R``) on loopback;
* ``zenoh_and_queues_ms``: the round trip less the sum of the parts (transport, routing, the
  server's inbox and worker hand-off).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from services.simulator import gl

ROOT = Path(__file__).resolve().parents[2]


def register(targets: argparse._SubParsersAction) -> None:
    p = targets.add_parser("chunk", help="chunk round trip over Zenoh, part by part")
    p.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    p.add_argument("--checkpoint", type=Path, default=ROOT / "checkpoints" / "bi-vla-default")
    p.add_argument("--task", default="two-target")
    p.add_argument("--iterations", type=int, default=50)
    p.add_argument("--runtimes", default="torch,openvino,auto",
                   help="comma-separated, in order (auto: the default runtime)")  # fmt: skip
    p.set_defaults(func=run)


def real_observation(policy: Any, task: str, condition: str = "up", seed: int = 100) -> Any:
    """The observation a lockstep robot sends at the start of a ``task`` episode."""
    from services.evaluation.trials.results import TrialSpec
    from services.evaluation.trials.trial import TrialRunner

    runner = TrialRunner(policy, task)
    try:
        spec = TrialSpec(condition, seed, runner.task.instruction(condition))
        return runner.observe_at(spec, 0.0)
    finally:
        runner.close()


def median_ms(call: Callable[[], Any], iterations: int) -> float:
    call()
    times = []
    for _ in range(iterations):
        start = time.perf_counter()
        call()
        times.append((time.perf_counter() - start) * 1e3)
    return round(float(np.median(times)), 3)


def parts(policy: Any, observation: Any, iterations: int) -> dict[str, float]:
    """Median ms of each part of a chunk query, alone (see the module docstring)."""
    from bivla.codec import decode, encode
    from bivla.messages import ActionChunk, Observation
    from services.policy.processing import decode_frame, prepare_image

    payload = encode(observation)
    frames = [observation.overhead, observation.gripper]
    rgb = [decode_frame(f) for f in frames]
    state, images, text = policy.prepare(observation)
    batch = (state[None], images[None], None if text is None else text[None])
    chunk = policy.predict(observation)
    reply = encode(chunk)
    size = policy.config.image_size
    return {
        "encode_observation": median_ms(lambda: encode(observation), iterations),
        "decode_observation": median_ms(lambda: decode(payload, Observation), iterations),
        "jpeg_decode": median_ms(lambda: [decode_frame(f) for f in frames], iterations),
        "preprocess": median_ms(lambda: [prepare_image(x, size) for x in rgb], iterations),
        "model": median_ms(lambda: policy.runtime.run(*batch), iterations),
        "encode_chunk": median_ms(lambda: encode(chunk), iterations),
        "decode_chunk": median_ms(lambda: decode(reply, ActionChunk), iterations),
    }


@contextmanager
def policy_server(checkpoint: Path, runtime: str, endpoint: str) -> Iterator[subprocess.Popen]:
    """A policy server process on the router at ``endpoint``, stopped with SIGINT after."""
    env = {**os.environ, "BIVLA_ZENOH_MODE": "client", "BIVLA_ZENOH_CONNECT": endpoint}
    process = subprocess.Popen(
        [sys.executable, "-m", "services.policy", "--checkpoint", str(checkpoint),
         "--runtime", runtime, "--log-level", "WARNING"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        yield process
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def round_trip(session: Any, observation: Any, iterations: int, ready_s: float = 120.0) -> float:
    """Median ms of ``bivla.bus.request`` of ``observation``, once a server answers."""
    from bivla import keys
    from bivla.bus.rpc import request
    from bivla.errors import BivlaError
    from bivla.messages import ActionChunk

    deadline = time.monotonic() + ready_s
    while True:
        try:
            request(session, keys.POLICY_CHUNK, observation, ActionChunk, timeout=2.0)
            break
        except BivlaError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
    ask = lambda: request(session, keys.POLICY_CHUNK, observation, ActionChunk)  # noqa: E731
    return median_ms(ask, iterations)


def measure(checkpoint: Path, task: str, runtimes: list[str], iterations: int) -> dict[str, Any]:
    """Parts and round trip per runtime (see the module docstring)."""
    from bivla.bus import BusSettings, embedded_router, open_session
    from services.policy.inference import Policy

    report: dict[str, Any] = {}
    observation = real_observation(Policy.load(checkpoint, runtime="torch"), task)
    port = _free_port()
    with embedded_router([f"tcp/127.0.0.1:{port}"]) as listen:
        bus = BusSettings(mode="client", connect=listen, connect_timeout_ms=5000)
        with open_session(bus) as session:
            for runtime in runtimes:
                policy = Policy.load(checkpoint, runtime=runtime)
                split = parts(policy, observation, iterations)
                with policy_server(checkpoint, runtime, listen[0]):
                    total = round_trip(session, observation, iterations)
                report[runtime] = {
                    "runtime_used": policy.runtime.name,
                    "parts_ms": split, "parts_sum_ms": round(sum(split.values()), 3),
                    "round_trip_ms": total,
                    "zenoh_and_queues_ms": round(total - sum(split.values()), 3),
                    "inference_ms": round(split["jpeg_decode"] + split["preprocess"]
                                          + split["model"], 3),
                }  # fmt: skip
    return report


def _free_port() -> int:
    """A TCP port nothing listens on at 127.0.0.1 now (the router takes it right after)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    runtimes = [r.strip() for r in args.runtimes.split(",") if r.strip()]
    report = {
        "target": "chunk", "checkpoint": str(args.checkpoint), "task": args.task,
        "iterations": args.iterations, "threads": 1,
        "runtimes": measure(args.checkpoint, args.task, runtimes, args.iterations),
    }  # fmt: skip
    print(json.dumps(report, indent=1))
    return 0
