"""``bivla router``: an embedded Zenoh router for local runs where no ``zenohd`` is installed."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from bivla.bus import DEFAULT_ROUTER_ENDPOINT, open_session, router_settings
from bivla.bus.router import warn_if_open
from bivla.lifecycle import shutdown_on_signals

USERS_FILE_ENV = "BIVLA_ZENOH_USERS_FILE"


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
    add_users_file_argument(parser)
    parser.set_defaults(func=run)


def add_users_file_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--users-file",
        type=Path,
        default=os.environ.get(USERS_FILE_ENV) or None,
        metavar="FILE",
        help="user:password lines: every session must authenticate as one of them (sessions "
        f"set BIVLA_ZENOH_USER and BIVLA_ZENOH_PASSWORD; env {USERS_FILE_ENV})",
    )


def run(args: argparse.Namespace) -> int:
    listen = args.listen or [DEFAULT_ROUTER_ENDPOINT]
    settings = router_settings(listen, args.users_file)
    warn_if_open(settings)
    with shutdown_on_signals() as stop, open_session(settings):
        print(f"bivla router listening on {', '.join(listen)}", file=sys.stderr, flush=True)
        stop.wait()
    return 0
