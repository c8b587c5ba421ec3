"""Loopback ports for tests that run real Zenoh routers."""

from __future__ import annotations

import socket

# Fixed loopback ports, away from the default 7447 a developer's `bivla up` may be using.
ROUTER_PORTS = range(27447, 27547)


def free_port(candidates: range = ROUTER_PORTS) -> int:
    """The first port of ``candidates`` that nothing listens on at 127.0.0.1."""
    for port in candidates:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError(f"no free loopback port in {candidates}")
