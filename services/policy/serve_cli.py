"""``bivla policy serve`` / ``python -m services.policy``: run the policy server on the Zenoh
network (flags -> :class:`PolicySettings` -> :func:`services.policy.serving.main.serve`);
``bivla policy export|compile``."""

from __future__ import annotations

import argparse
from pathlib import Path

from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.settings import load_settings
from services.policy.runtime.names import RUNTIME_HELP, RUNTIMES
from services.policy.serving.settings import PolicySettings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", help="checkpoint folder (env BIVLA_POLICY_CHECKPOINT)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto")
    parser.add_argument("--threads", type=int, help="CPU threads (default 1)")
    parser.add_argument("--runtime", choices=RUNTIMES,
                        help=RUNTIME_HELP + "; default auto, env BIVLA_POLICY_RUNTIME")  # fmt: skip
    parser.add_argument("--instance", help="replica id for bivla/alive/policy/<id>")
    add_bus_arguments(parser)


def settings_from(args: argparse.Namespace) -> PolicySettings:
    """``BIVLA_POLICY_*`` from the environment, the flags given over them."""
    return load_settings(
        PolicySettings,
        checkpoint=args.checkpoint,
        device=args.device,
        threads=args.threads,
        instance=args.instance,
        runtime=args.runtime,
    )


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "policy",
        help="the policy server (bivla/policy/chunk)",
        description="Policy server commands.",
    )
    commands = parser.add_subparsers(dest="policy_command", required=True, metavar="COMMAND")
    serve = commands.add_parser(
        "serve",
        help="answer bivla/policy/chunk with a checkpoint's chunks",
        description="Load a checkpoint, warm up, then answer bivla/policy/chunk until Ctrl-C. "
        "Stateless: start several (with --instance) to serve one robot.",
    )
    add_arguments(serve)
    serve.set_defaults(func=run_serve)
    export = commands.add_parser(
        "export",
        help="copy a checkpoint for shipping (float16 weights, no training state)",
        description="Write config, stats and weights of SOURCE into TARGET; --float32 keeps "
        "full precision.",
    )
    export.add_argument("source", type=Path, help="trained checkpoint folder")
    export.add_argument("target", type=Path, help="folder to write")
    export.add_argument("--float32", action="store_true", help="keep float32 weights")
    export.set_defaults(func=_export)
    compile_ = commands.add_parser(
        "compile",
        help="build (or check) the OpenVINO export of a checkpoint in the cache",
        description="Convert CHECKPOINT's weights for the openvino runtime and check it gives "
        "the torch model's chunks; policy serve, bivla run and bivla eval do this on first "
        "load. The cache is $BIVLA_POLICY_CACHE, else ~/.cache/bivla/policy.",
    )
    compile_.add_argument("checkpoint", type=Path, help="checkpoint folder")
    compile_.add_argument("--cache", type=Path, default=None, help="cache folder to use")
    compile_.add_argument("--threads", type=int, default=1)
    compile_.set_defaults(func=_compile)


def _export(args: argparse.Namespace) -> int:
    from services.policy.checkpoint import export_checkpoint

    weights = export_checkpoint(args.source, args.target, half=not args.float32)
    print(f"wrote {args.target} ({weights.stat().st_size / 1e6:.1f} MB of weights)")
    return 0


def _compile(args: argparse.Namespace) -> int:
    import time

    from services.policy.inference import Policy
    from services.policy.runtime.export import default_cache_root

    start = time.perf_counter()
    policy = Policy.load(args.checkpoint, "cpu", args.threads, "openvino", args.cache)
    folder = getattr(policy.runtime, "folder", None)
    root = args.cache or default_cache_root()
    print(f"{policy.model_id}: openvino export {folder or root} checked against torch "
          f"({time.perf_counter() - start:.1f} s)")  # fmt: skip
    return 0


def run_serve(args: argparse.Namespace) -> int:
    """``bivla policy serve`` and ``python -m services.policy``: flags -> settings -> serve."""
    from services.policy.serving.main import serve  # the model and zenoh: not for --help

    return serve(settings_from(args), bus_settings_from(args))
