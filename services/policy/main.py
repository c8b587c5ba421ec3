"""Entry point of the policy server: settings -> model + warm-up -> session -> queryable.

Run as ``python -m services.policy --checkpoint DIR`` or ``bivla policy serve --checkpoint DIR``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from bivla import keys
from bivla.bus import Presence, Service, open_session
from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.lifecycle import shutdown_on_signals
from bivla.messages import Observation
from bivla.settings import load_settings

log = logging.getLogger("bivla.policy")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", help="checkpoint folder (env BIVLA_POLICY_CHECKPOINT)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto")
    parser.add_argument("--threads", type=int, help="CPU threads (default 1)")
    parser.add_argument("--runtime", choices=("auto", "openvino", "torch"),
                        help="inference runtime (default auto: OpenVINO on CPU, torch on CUDA; "
                        "env BIVLA_POLICY_RUNTIME)")  # fmt: skip
    parser.add_argument("--instance", help="replica id for bivla/alive/policy/<id>")
    add_bus_arguments(parser)


def serve(args: argparse.Namespace) -> int:
    from services.policy.inference import Policy
    from services.policy.server import ChunkServer
    from services.policy.settings import PolicySettings

    settings = load_settings(
        PolicySettings,
        checkpoint=args.checkpoint,
        device=args.device,
        threads=args.threads,
        instance=args.instance,
        runtime=args.runtime,
    )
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
    with shutdown_on_signals() as stop, open_session(bus_settings_from(args)) as session:
        with (
            Service(session, keys.POLICY_CHUNK, Observation, server, workers=1),
            Presence(session, "policy", settings.instance) as presence,
        ):
            while not stop.wait(0.5):
                presence.beat()
    return 0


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
