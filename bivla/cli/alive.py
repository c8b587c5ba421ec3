"""``bivla alive [SERVICE]``: which services hold a liveliness token (exit 1 if SERVICE is not).

Used by docker compose health checks and by people wondering what is running.
"""

from __future__ import annotations

import argparse
import json

from bivla import keys
from bivla.cli.bus_args import add_bus_arguments, bus_settings_from


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "alive", help="list live services (liveliness tokens)", description=__doc__
    )
    parser.add_argument("service", nargs="?", help="exit 0 only if this service is up")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--timeout", type=float, default=2.0, help="query timeout, s")
    add_bus_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from bivla.bus import live_tokens, open_session

    with open_session(bus_settings_from(args)) as session:
        tokens = live_tokens(session, args.timeout)
    services = sorted({keys.service_of_alive_key(t) or t for t in tokens})
    if args.json:
        print(json.dumps({"services": services, "tokens": tokens}))
    else:
        for token in tokens:
            print(token)
    if args.service is not None:
        return 0 if args.service in services else 1
    return 0
