"""``bivla bench <target>``: benchmarks that print JSON (medians and ratios, never unit tests).

Each target lives beside the code it measures, in a module exposing ``register(subparsers)``,
registered as an entry point of the group ``bivla.benches`` (``pyproject.toml``).
"""

from __future__ import annotations

import argparse

from bivla.cli.plugins import register_group


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "bench",
        help="run a benchmark and print JSON",
        description="Benchmarks of the running system; each prints one JSON document.",
    )
    targets = parser.add_subparsers(dest="target", required=True, metavar="TARGET")
    register_group("bivla.benches", targets)
