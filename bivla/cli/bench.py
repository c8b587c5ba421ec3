"""``bivla bench <target>``: benchmarks that print JSON (medians and ratios, never unit tests).

Each target lives beside the code it measures, in a module exposing ``register(subparsers)``.
"""

from __future__ import annotations

import argparse
import importlib

BENCH_MODULES: tuple[str, ...] = (
    "bivla.deploy.memory",
    "services.controller.clients.bench",
    "services.evaluation.bench",
    "services.evaluation.roundtrip",
    "services.gateway.bench",
    "services.interop.bench",
    "services.language.bench",
    "services.policy.bench",
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "bench",
        help="run a benchmark and print JSON",
        description="Benchmarks of the running system; each prints one JSON document.",
    )
    targets = parser.add_subparsers(dest="target", required=True, metavar="TARGET")
    for name in BENCH_MODULES:
        importlib.import_module(name).register(targets)
