"""``bivla bench language``: start-up, latency and memory of the language service per encoder.

For every encoder whose weights are on this machine: an embedded router on a free loopback port,
the service as a real process (``python -m services.language``), and from this process:

- ``startup_s``: process start to its liveliness token (imports, model load, warm-up);
- ``first_query_ms``: the first query ever (an uncached text) over Zenoh;
- ``uncached_query_ms``: median over fresh texts over Zenoh (encode + round trip);
- ``cached_query_ms``: median and p99 of the same text over Zenoh (cache hit: the round trip);
- ``direct_encode_ms``: median of ``encoder.encode([text])`` in this process, no Zenoh;
- ``rss_mb`` / ``peak_rss_mb``: the service's resident memory after the queries;
- ``exit_s``: SIGTERM to process exit.

Encoders without weights are reported as ``"skipped: weights not found"``, never replaced.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from services.language.encoders.base import ENCODERS, EncoderOptions


def register(targets: argparse._SubParsersAction) -> None:
    parser = targets.add_parser(
        "language",
        help="language service: start-up, uncached/cached latency over Zenoh, memory",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument(
        "--encoder", action="append", choices=sorted(ENCODERS), help="encoder(s) (default all)"
    )
    parser.add_argument("--queries", type=int, default=200, help="cached queries (default 200)")
    parser.add_argument("--fresh", type=int, default=20, help="uncached texts (default 20)")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument(
        "--model",
        action="append",
        type=_model_arg,
        default=[],
        metavar="ENCODER=ID_OR_FOLDER",
        help="weights of one encoder (repeatable), e.g. siglip=/models/siglip; default: the "
        "encoder's own default (BIVLA_LANGUAGE_MODEL is not used here)",
    )
    parser.set_defaults(func=run)


def _model_arg(text: str) -> tuple[str, str]:
    name, sep, ref = text.partition("=")
    if not sep or name not in ENCODERS or not ref:
        raise argparse.ArgumentTypeError(
            f"expected ENCODER=ID_OR_FOLDER with ENCODER one of {', '.join(sorted(ENCODERS))}"
        )
    return name, ref


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextmanager
def _router() -> Iterator[str]:
    from bivla.bus import embedded_router

    with embedded_router([f"tcp/127.0.0.1:{_free_port()}"]) as listen:
        yield listen[0]


def _ms(samples: list[float]) -> dict[str, float]:
    """Median and p99 of durations in seconds, as ms."""
    values = np.asarray(samples) * 1e3
    return {
        "median": round(float(np.median(values)), 3),
        "p99": round(float(np.percentile(values, 99)), 3),
        "n": len(samples),
    }


def _timed(call: Callable[[], object]) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def _memory_mb(pid: int) -> dict[str, float]:
    """VmRSS and VmHWM of ``pid`` from /proc (Linux), MB."""
    fields: dict[str, float] = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            fields[key] = round(int(value.split()[0]) / 1024, 1)
    return {"rss_mb": fields.get("VmRSS", 0.0), "peak_rss_mb": fields.get("VmHWM", 0.0)}


def _start_service(
    options: EncoderOptions, encoder: str, endpoint: str, session: Any
) -> tuple[Any, float]:
    """Start the service process; return it and the seconds until its liveliness token."""
    from bivla import keys

    up = threading.Event()
    token = session.liveliness().declare_subscriber(keys.alive_any("language"), lambda s: up.set())
    env = dict(os.environ)
    env.update(
        BIVLA_ZENOH_MODE="client",
        BIVLA_ZENOH_CONNECT=endpoint,
        BIVLA_LANGUAGE_ENCODER=encoder,
        BIVLA_LANGUAGE_TORCH_THREADS=str(options.torch_threads),
    )
    env.pop("BIVLA_LANGUAGE_MODEL", None)
    if options.model is not None:
        env["BIVLA_LANGUAGE_MODEL"] = options.model
    start = time.perf_counter()
    process = subprocess.Popen(
        [sys.executable, "-m", "services.language"], env=env, stderr=subprocess.PIPE, text=True
    )
    while not up.wait(0.1):
        if process.poll() is not None:
            token.undeclare()
            raise RuntimeError(f"service exited with {process.returncode}: {process.stderr.read()}")
        if time.perf_counter() - start > 300:
            process.kill()
            raise RuntimeError("service did not become ready in 300 s")
    elapsed = time.perf_counter() - start
    token.undeclare()
    return process, elapsed


def _stop_service(process: Any) -> float:
    """SIGTERM the service; seconds until it exited."""
    start = time.perf_counter()
    process.send_signal(signal.SIGTERM)
    try:
        process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
    return round(time.perf_counter() - start, 3)


def _query_figures(session, fresh: int, queries: int) -> dict[str, Any]:
    from bivla import keys
    from bivla.bus import request
    from bivla.messages import EmbedReply, EmbedRequest

    def ask(text: str) -> EmbedReply:
        return request(session, keys.LANGUAGE_EMBED, EmbedRequest(texts=[text]), EmbedReply, 30)

    first = _timed(lambda: ask("put the ball in the upper box, please"))
    uncached = [_timed(lambda i=i: ask(f"move ball {i} to box {i % 3}")) for i in range(fresh)]
    reply = ask("put ball upward")
    cached = [_timed(lambda: ask("put ball upward")) for _ in range(queries)]
    return {
        "dim": reply.dim,
        "first_query_ms": round(first * 1e3, 3),
        "uncached_query_ms": _ms(uncached),
        "cached_query_ms": _ms(cached),
    }


def _direct_figures(encoder_name: str, options: EncoderOptions, fresh: int) -> dict[str, Any]:
    from services.language.encoders import create_encoder

    start = time.perf_counter()
    encoder = create_encoder(encoder_name, options)
    load_s = time.perf_counter() - start
    first = _timed(lambda: encoder.encode(["warm-up text"]))
    samples = [
        _timed(lambda i=i: encoder.encode([f"place cube {i} on the left"])) for i in range(fresh)
    ]
    return {
        "model": encoder.model,
        "load_s_in_process": round(load_s, 3),
        "direct_first_encode_ms": round(first * 1e3, 3),
        "direct_encode_ms": _ms(samples),
    }


def bench_encoder(name: str, endpoint: str, args: argparse.Namespace) -> dict[str, Any] | str:
    """Figures of one encoder, or why it was skipped."""
    from bivla.bus import BusSettings, open_session
    from services.language.encoders import find_weights
    from services.language.errors import MissingWeightsError

    options = EncoderOptions(model=dict(args.model).get(name), torch_threads=args.torch_threads)
    try:
        folder = find_weights(name, options)
    except MissingWeightsError:
        return "skipped: weights not found"
    bus = BusSettings(mode="client", connect=[endpoint], connect_timeout_ms=5000)
    with open_session(bus) as session:
        process, startup = _start_service(options, name, endpoint, session)
        try:
            figures = {
                "startup_s": round(startup, 3),
                **_query_figures(session, args.fresh, args.queries),
            }
            figures.update(_memory_mb(process.pid))
        finally:
            figures_exit = _stop_service(process)
    figures["exit_s"] = figures_exit
    figures.update(_direct_figures(name, options, args.fresh))
    figures["weights"] = str(folder)
    return figures


def _machine(threads: int) -> dict[str, Any]:
    import torch
    import transformers

    return {
        "cpus": os.cpu_count(),
        "load_average_1m": round(os.getloadavg()[0], 2),
        "torch": torch.__version__,
        "transformers": transformers.__version__,
        "torch_threads": threads,
        "route": "client -> embedded router -> service (loopback)",
    }


def run(args: argparse.Namespace) -> int:
    names = args.encoder or list(ENCODERS)
    results: dict[str, Any] = {}
    with _router() as endpoint:
        for name in names:
            results[name] = bench_encoder(name, endpoint, args)
    report = {"bench": "language", "machine": _machine(args.torch_threads), "encoders": results}
    if args.json:
        print(json.dumps(report))
    else:
        print(_summary(report))
    return 0


def _summary(report: dict[str, Any]) -> str:
    lines = [f"language bench ({report['machine']['cpus']} CPUs, {report['machine']['route']})"]
    for name, figures in report["encoders"].items():
        if isinstance(figures, str):
            lines.append(f"  {name:<10} {figures}")
            continue
        uncached, cached = figures["uncached_query_ms"], figures["cached_query_ms"]
        lines.append(
            f"  {name:<10} start-up {figures['startup_s']:.1f} s, first query "
            f"{figures['first_query_ms']:.1f} ms, uncached {uncached['median']:.1f} ms, "
            f"cached {cached['median']:.3f} ms (p99 {cached['p99']:.3f}), direct encode "
            f"{figures['direct_encode_ms']['median']:.1f} ms, RSS {figures['rss_mb']:.0f} MB"
        )
    return "\n".join(lines)
