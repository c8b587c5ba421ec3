"""The policy server's wiring: settings -> model + warm-up -> session -> queryable.

:func:`serve` takes typed settings; :mod:`services.policy.serve_cli` reads them from the flags
(``python -m services.policy --checkpoint DIR``, ``bivla policy serve --checkpoint DIR``).
"""

from __future__ import annotations

import logging
import threading

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, open_session
from bivla.lifecycle import shutdown_on_signals, skip_final_collection, unless_stopped
from bivla.messages import Observation
from services.policy.serving.server import (
    ChunkServer,  # numpy only: torch loads with the checkpoint
)
from services.policy.serving.settings import PolicySettings

log = logging.getLogger("bivla.policy")


def serve(settings: PolicySettings, bus: BusSettings) -> int:
    """Load and warm up (a signal cuts this short too), then serve until SIGINT/SIGTERM."""
    with shutdown_on_signals() as stop:
        log.info("loading checkpoint %s (runtime %s)", settings.checkpoint, settings.runtime)
        server = unless_stopped(stop, lambda: _warm_server(settings), "policy-load")
        if server is not None:
            _answer_until(stop, server, settings, bus)
        else:
            log.info("stopped during start-up")
    skip_final_collection()
    return 0


def _warm_server(settings: PolicySettings) -> ChunkServer:
    """The checkpoint loaded on its runtime (exported on first use: seconds) and warmed up."""
    from services.policy.inference import Policy

    policy = Policy.load(
        settings.checkpoint, settings.torch_device(), settings.threads, settings.runtime,
        settings.cache,
    )  # fmt: skip
    server = ChunkServer(policy)
    warm_ms = server.warm_up()
    log.info(
        "policy %s (%s, encoder %s) on %s, runtime %s: %.1f ms per chunk after warm-up",
        policy.model_id,
        policy.config.variant,
        policy.encoder,
        policy.device,
        policy.runtime.name,
        warm_ms,
    )
    return server


def _answer_until(
    stop: threading.Event, server: ChunkServer, settings: PolicySettings, bus: BusSettings
) -> None:
    with open_session(bus) as session:
        with (
            Service(session, keys.POLICY_CHUNK, Observation, server, workers=1),
            Presence(session, "policy", settings.instance) as presence,
        ):
            while not stop.wait(0.5):
                presence.beat()
