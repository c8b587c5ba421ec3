"""``bivla router``: an embedded Zenoh router for local runs where no ``zenohd`` is installed."""

from __future__ import annotations

import argparse
import sys

from bivla.bus import DEFAULT_ROUTER_ENDPOINT, open_session, router_settings
from bivla.lifecycle import shutdown_on_signals


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "router",
        help="run an embedded Zenoh router (multicast scouting off)",
        description="Run a Zenoh router in this process until Ctrl-C / SIGTERM.",
    )
    parser.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on (repeatable), default {DEFAULT_ROUTER_ENDPOINT}",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    listen = args.listen or [DEFAULT_ROUTER_ENDPOINT]
    with shutdown_on_signals() as stop, open_session(router_settings(listen)):
        print(f"bivla router listening on {', '.join(listen)}", file=sys.stderr, flush=True)
        stop.wait()
    return 0
