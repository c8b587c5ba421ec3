"""``bivla up``: the whole system as local processes (router, language, policy, robot,
recorder, gateway), from the one topology in bivla/deploy/topology.py."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

from bivla.deploy.topology import (
    DATA_DIR,
    DEFAULT_CHECKPOINT,
    GATEWAY_PORT,
    ROUTER_PORT,
    topology,
)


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


def launcher_for(args: argparse.Namespace, out=sys.stdout, only: set[str] | None = None):
    """A launcher of the topology for ``args`` (router on 127.0.0.1:``args.port``), limited to
    the services named in ``only`` when given; returns it and the router endpoint."""
    from bivla.deploy.launcher import Launcher

    endpoint = f"tcp/127.0.0.1:{args.port}"
    services = [
        spec if spec.name != "router" else replace(spec, args=("router", "--listen", endpoint))
        for spec in topology(args.checkpoint, args.data, args.clock, args.encoder)
        if only is None or spec.name in only
    ]
    env = {
        **os.environ,
        "BIVLA_ZENOH_MODE": "client",
        "BIVLA_ZENOH_CONNECT": endpoint,
        "BIVLA_ZENOH_CONNECT_TIMEOUT_MS": "-1",
        "PYTHONUNBUFFERED": "1",
        "BIVLA_GATEWAY_PORT": str(args.gateway_port),
    }
    return Launcher(services, env, out, is_up=lambda name: False), endpoint


def run(args: argparse.Namespace) -> int:
    from bivla.deploy.launcher import running
    from bivla.lifecycle import shutdown_on_signals

    if not Path(args.checkpoint).is_dir():
        print(f"bivla up: no policy checkpoint at {args.checkpoint} (see --checkpoint)",
              file=sys.stderr)  # fmt: skip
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
