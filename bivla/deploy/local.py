"""The topology as local processes on one machine (``bivla up``, ``bivla demo``, ``bivla run``'s
own services, ``bivla reproduce``'s collection): which services, with which environment."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TextIO

from bivla.deploy.launcher import Launcher
from bivla.deploy.topology import DATA_DIR, DEFAULT_CHECKPOINT, GATEWAY_PORT, ROUTER_PORT, topology


@dataclass(frozen=True)
class LocalSystem:
    """What the local services run with.

    Attributes:
        checkpoint: the policy's checkpoint folder. data: the recordings' root folder.
        clock: the robot's, ``realtime`` or ``lockstep``. encoder: the language service's.
        port: the router's TCP port on 127.0.0.1. gateway_port: the gateway's HTTP port.
        listen: more router endpoints (e.g. ``tcp/0.0.0.0:7447``). users_file: the router's
            ``user:password`` file, or ``None`` (no authentication).
    """

    checkpoint: str = DEFAULT_CHECKPOINT
    data: str = DATA_DIR
    clock: str = "realtime"
    encoder: str = "minilm"
    port: int = ROUTER_PORT
    gateway_port: int = GATEWAY_PORT
    listen: tuple[str, ...] = ()
    users_file: Path | None = None

    @property
    def endpoint(self) -> str:
        """The router's loopback endpoint, which every local service connects to."""
        return f"tcp/127.0.0.1:{self.port}"


def local_launcher(
    system: LocalSystem, out: TextIO = sys.stdout, only: set[str] | None = None
) -> tuple[Launcher, str]:
    """A launcher of the topology for ``system``, limited to the services named in ``only``
    when given; returns it and the router endpoint."""
    endpoint = system.endpoint
    services = [
        spec if spec.name != "router" else replace(spec, args=_router_args(system))
        for spec in topology(system.checkpoint, system.data, system.clock, system.encoder)
        if only is None or spec.name in only
    ]
    env = {
        **os.environ,
        "BIVLA_ZENOH_MODE": "client",
        "BIVLA_ZENOH_CONNECT": endpoint,
        "BIVLA_ZENOH_CONNECT_TIMEOUT_MS": "-1",
        "PYTHONUNBUFFERED": "1",
        "BIVLA_GATEWAY_PORT": str(system.gateway_port),
    }
    return Launcher(services, env, out, is_up=lambda name: False), endpoint


def _router_args(system: LocalSystem) -> tuple[str, ...]:
    listen = [system.endpoint, *system.listen]
    users = system.users_file
    return ("router", *(a for e in listen for a in ("--listen", e)),
            *(("--users-file", str(users)) if users else ()))  # fmt: skip
