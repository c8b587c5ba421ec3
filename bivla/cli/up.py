"""``bivla up``: the whole system as local processes (router, language, policy, robot,
recorder, gateway), from the one topology in bivla/deploy/topology.py."""

from __future__ import annotations

import argparse
import os
import sys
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


def launcher_for(args: argparse.Namespace, out=sys.stdout):
    """A :class:`~bivla.deploy.launcher.Launcher` for ``args`` (router on loopback)."""
    from bivla.deploy.launcher import Launcher

    endpoint = f"tcp/127.0.0.1:{args.port}"
    services = [
        spec
        if spec.name != "router"
        else type(spec)(spec.name, spec.module, ("router", "--listen", endpoint))
        for spec in topology(args.checkpoint, args.data, args.clock, args.encoder)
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
    from bivla.bus import BusSettings, open_session
    from bivla.cli.alive import live_tokens
    from bivla.keys import service_of_alive_key
    from bivla.lifecycle import shutdown_on_signals

    if not Path(args.checkpoint).is_dir():
        print(
            f"bivla up: no policy checkpoint at {args.checkpoint} (see --checkpoint)",
            file=sys.stderr,
        )
        return 2
    launcher, endpoint = launcher_for(args)
    with shutdown_on_signals() as stop:
        try:
            launcher.start(launcher.services[0])  # the router first: the session needs it
            with open_session(BusSettings(connect=[endpoint], connect_timeout_ms=10_000)) as s:
                launcher.is_up = lambda name: (
                    name in {service_of_alive_key(t) for t in live_tokens(s, timeout=1.0)}
                )
                launcher.up(args.timeout)
                launcher.say(
                    f"bivla up: all services are up; router {endpoint}, gateway "
                    f"http://127.0.0.1:{args.gateway_port}/ ; Ctrl-C stops everything"
                )
                launcher.watch(stop)
        finally:
            launcher.say("bivla up: stopping ...")
            launcher.down()
    return 0
