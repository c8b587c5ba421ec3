"""``bivla gateway`` / ``python -m services.gateway``: the operator's HTTP API and web page."""

from __future__ import annotations

import argparse

from bivla.cli.bus_args import add_bus_arguments, bus_settings_from

DESCRIPTION = (
    "Serve the operator's HTTP API (OpenAPI at /docs), live events (SSE at /events), cameras "
    "and the web page at /. Settings from BIVLA_GATEWAY_* env: HOST (default 127.0.0.1), "
    "PORT (8080), TOKEN (bearer token for mutating endpoints; unset: none), CORS_ORIGINS "
    "(comma-separated; empty: CORS off), ROBOTS (default omx0), BODY_LIMIT (bytes)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", help="address to bind (env BIVLA_GATEWAY_HOST, 127.0.0.1)")
    parser.add_argument("--port", type=int, help="TCP port (env BIVLA_GATEWAY_PORT, 8080)")
    parser.add_argument(
        "--robot",
        action="append",
        dest="robots",
        metavar="ID",
        help="robot id to operate (repeatable; env BIVLA_GATEWAY_ROBOTS, omx0)",
    )
    add_bus_arguments(parser)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "gateway", help="run the operator HTTP API and web page", description=DESCRIPTION
    )
    add_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from bivla.settings import load_settings
    from services.gateway.main import serve
    from services.gateway.settings import GatewaySettings

    settings = load_settings(GatewaySettings, host=args.host, port=args.port, robots=args.robots)
    return serve(settings, bus_settings_from(args))
