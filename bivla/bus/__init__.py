"""Zenoh helpers: settings -> config, sessions, presence, worker-thread subscribers and queries.

Everything that touches zenoh directly lives here or in a service's ``main``/transport module;
logic modules never import zenoh.
"""

from bivla.bus.config import DEFAULT_ROUTER_ENDPOINT, BusSettings, zenoh_config
from bivla.bus.inbox import Inbox, InboxStats, Overflow
from bivla.bus.presence import Presence, live_services, live_tokens
from bivla.bus.router import embedded_router, router_settings, run_router
from bivla.bus.rpc import Handler, Service, request
from bivla.bus.session import init_zenoh_logging, open_session
from bivla.bus.subscriber import Raw, Received, Subscription
from bivla.errors import RequestError

__all__ = [
    "DEFAULT_ROUTER_ENDPOINT",
    "BusSettings",
    "Handler",
    "Inbox",
    "InboxStats",
    "Overflow",
    "Presence",
    "Raw",
    "Received",
    "RequestError",
    "Service",
    "Subscription",
    "embedded_router",
    "init_zenoh_logging",
    "live_services",
    "live_tokens",
    "open_session",
    "request",
    "router_settings",
    "run_router",
    "zenoh_config",
]
