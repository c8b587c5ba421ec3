"""Entry point of the ``bivla`` console script.

Every command module exposes ``register(subparsers)`` which adds its parser and sets
``func=<callable(args) -> int>``. Modules import their heavy dependencies (torch, mujoco) inside
the command function, so ``bivla --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from bivla import __version__
from bivla.errors import BivlaError

COMMAND_MODULES: tuple[str, ...] = (
    "bivla.cli.topics",
    "bivla.cli.echo",
    "bivla.cli.router",
    "bivla.cli.alive",
    "bivla.cli.bench",
    "services.simulator.cli",
    "services.recorder.cli",
    "services.recorder.collect_cli",
    "services.interop.cli",
    "services.controller.teleop.cli",
    "services.controller.robot.cli",
    "services.arms.cli",
    "services.controller.replay.cli",
    "services.policy.serve_cli",
    "services.controller.clients.run",
    "bivla.cli.up",
    "bivla.cli.demo",
    "bivla.cli.compose",
    "services.language.cli",
    "services.gateway.cli",
    "services.policy.cli",
    "services.evaluation.eval_cli",
    "services.evaluation.probe_cli",
    "services.evaluation.reproduce_cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bivla",
        description="Bi-VLA: bilateral control-based imitation learning with vision-language "
        "fusion, over a Zenoh network and a MuJoCo workcell.",
    )
    parser.add_argument("--version", action="version", version=f"bivla {__version__}")
    parser.add_argument(
        "--log-level", default="WARNING", help="python log level (DEBUG, INFO, WARNING, ...)"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    try:
        return int(args.func(args) or 0)
    except BivlaError as exc:
        print(f"bivla {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # `bivla echo ... | head`: the reader left; exit quietly like other Unix tools.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
