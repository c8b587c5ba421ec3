"""Entry point of the ``bivla`` console script.

Every command module exposes ``register(subparsers)`` which adds its parser and sets
``func=<callable(args) -> int>``; the modules register themselves as entry points of the group
``bivla.commands`` (``pyproject.toml``), so this core names no service. Modules import their
heavy dependencies (torch, mujoco) inside the command function, so ``bivla --help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from bivla import __version__
from bivla.cli.plugins import register_group, run_process_setup
from bivla.cli.standalone import LOG_FORMAT
from bivla.errors import BivlaError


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
    register_group("bivla.commands", sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    run_process_setup()  # before the command modules (and what they import) are loaded
    try:
        parser = build_parser()
    except BivlaError as exc:  # no commands registered: say how to install them
        print(f"bivla: error: {exc}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format=LOG_FORMAT)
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
