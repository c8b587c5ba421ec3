"""Entry point of the policy server: settings -> model + warm-up -> session -> queryable.

Run as ``python -m services.policy --checkpoint DIR`` or ``bivla policy serve --checkpoint DIR``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, open_session
from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.lifecycle import shutdown_on_signals, skip_final_collection, unless_stopped
from bivla.messages import Observation
from bivla.settings import load_settings
from services.policy.runtime_names import RUNTIME_HELP, RUNTIMES
from services.policy.server import ChunkServer  # numpy only: torch loads with the checkpoint
from services.policy.settings import PolicySettings

log = logging.getLogger("bivla.policy")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", help="checkpoint folder (env BIVLA_POLICY_CHECKPOINT)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto")
    parser.add_argument("--threads", type=int, help="CPU threads (default 1)")
    parser.add_argument("--runtime", choices=RUNTIMES,
                        help=RUNTIME_HELP + "; default auto, env BIVLA_POLICY_RUNTIME")  # fmt: skip
    parser.add_argument("--instance", help="replica id for bivla/alive/policy/<id>")
    add_bus_arguments(parser)


def serve(args: argparse.Namespace) -> int:
    """Load and warm up (a signal cuts this short too), then serve until SIGINT/SIGTERM."""
    settings = load_settings(
        PolicySettings,
        checkpoint=args.checkpoint,
        device=args.device,
        threads=args.threads,
        instance=args.instance,
        runtime=args.runtime,
    )
    with shutdown_on_signals() as stop:
        log.info("loading checkpoint %s (runtime %s)", settings.checkpoint, settings.runtime)
        server = unless_stopped(stop, lambda: _warm_server(settings), "policy-load")
        if server is not None:
            _answer_until(stop, server, settings, bus_settings_from(args))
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m services.policy", description="Policy server: answers bivla/policy/chunk."
    )
    add_arguments(parser)
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    return serve(args)


if __name__ == "__main__":
    sys.exit(main())
