"""Command-line flags that override :class:`~bivla.bus.BusSettings` (env ``BIVLA_ZENOH_*``)."""

from __future__ import annotations

import argparse

from bivla.bus import BusSettings
from bivla.settings import load_settings


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("zenoh network (defaults from BIVLA_ZENOH_* env)")
    group.add_argument("--mode", choices=("client", "peer", "router"), help="session mode")
    group.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="endpoint to connect to (repeatable), default tcp/127.0.0.1:7447",
    )
    group.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on"
    )


def bus_settings_from(args: argparse.Namespace) -> BusSettings:
    return load_settings(BusSettings, mode=args.mode, connect=args.connect, listen=args.listen)
