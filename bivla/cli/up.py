"""``bivla up``: the whole system as local processes (router, language, policy, robot,
recorder, gateway), from the one topology in bivla/deploy/topology.py."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from bivla.cli.router import add_users_file_argument
from bivla.deploy.local import LocalSystem, local_launcher
from bivla.deploy.topology import DATA_DIR, DEFAULT_CHECKPOINT, GATEWAY_PORT, ROUTER_PORT


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "up",
        help="run every service as local processes until Ctrl-C",
        description=__doc__ + " Logs are prefixed with the service name; Ctrl-C stops all.",
    )
    add_up_arguments(parser)
    parser.set_defaults(func=run)


def add_up_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint",
        default=DEFAULT_CHECKPOINT,
        help=f"policy checkpoint folder (default {DEFAULT_CHECKPOINT})",
    )
    parser.add_argument("--data", default=DATA_DIR, help="recordings folder root (default data)")
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--encoder", default="minilm", help="language encoder (default minilm)")
    parser.add_argument("--port", type=int, default=ROUTER_PORT, help="router port (loopback)")
    parser.add_argument(
        "--gateway-port",
        type=int,
        default=GATEWAY_PORT,
        help=f"gateway HTTP port on 127.0.0.1 (default {GATEWAY_PORT})",
    )
    parser.add_argument(
        "--timeout", type=float, default=180.0, help="seconds to wait for every service to come up"
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another endpoint for the router (repeatable), e.g. tcp/0.0.0.0:7447 to let other "
        "hosts join; give it --users-file",
    )
    add_users_file_argument(parser)


def system_from(args: argparse.Namespace) -> LocalSystem:
    """The local system of ``bivla up``'s flags (:func:`add_up_arguments`)."""
    users = getattr(args, "users_file", None)
    return LocalSystem(
        checkpoint=args.checkpoint, data=args.data, clock=args.clock, encoder=args.encoder,
        port=args.port, gateway_port=args.gateway_port, listen=tuple(getattr(args, "listen", ())),
        users_file=None if users is None else Path(users),
    )  # fmt: skip


def launcher_for(args: argparse.Namespace, out=sys.stdout, only: set[str] | None = None):
    """:func:`~bivla.deploy.local.local_launcher` of ``bivla up``'s flags."""
    return local_launcher(system_from(args), out, only)


def credentials_problem(args: argparse.Namespace, env: dict[str, str]) -> str | None:
    """Why the local services could not join an authenticating router (``None``: they can)."""
    if args.users_file is None:
        return None
    if not Path(args.users_file).is_file():
        return f"no users file at {args.users_file} (one user:password a line)"
    if not (env.get("BIVLA_ZENOH_USER") and env.get("BIVLA_ZENOH_PASSWORD")):
        return (
            "with --users-file, set BIVLA_ZENOH_USER and BIVLA_ZENOH_PASSWORD to one of its "
            "entries: the local services authenticate with them"
        )
    return None


def run(args: argparse.Namespace) -> int:
    from bivla.deploy.launcher import running
    from bivla.lifecycle import shutdown_on_signals

    if not Path(args.checkpoint).is_dir():
        print(f"bivla up: no policy checkpoint at {args.checkpoint} (see --checkpoint)",
              file=sys.stderr)  # fmt: skip
        return 2
    problem = credentials_problem(args, dict(os.environ))
    if problem is not None:
        print(f"bivla up: {problem}", file=sys.stderr)
        return 2
    launcher, endpoint = launcher_for(args)
    with shutdown_on_signals() as stop, running(launcher, endpoint, args.timeout):
        launcher.say(
            f"bivla up: all services are up; router {endpoint}, gateway "
            f"http://127.0.0.1:{args.gateway_port}/ ; Ctrl-C stops everything"
        )
        launcher.watch(stop)
        launcher.say("bivla up: stopping ...")
    return 0
