"""``python -m services.<name>``: one service's command without the ``bivla`` front end.

Each service's ``__main__`` is the only place its ``python -m`` command line is parsed: it hands
the flags the ``bivla`` subcommand uses (``add_arguments``) and that subcommand's function to
:func:`run_main`, which adds ``--log-level``, sets up logging and turns a
:class:`~bivla.errors.BivlaError` into a one-line message and exit status 2, as ``bivla`` does.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence
from typing import Final

from bivla.errors import BivlaError

LOG_FORMAT: Final = "%(asctime)s %(name)s %(levelname)s %(message)s"


def run_main(
    prog: str,
    name: str,
    description: str,
    add_arguments: Callable[[argparse.ArgumentParser], object],
    command: Callable[[argparse.Namespace], int | None],
    *,
    log_level: str = "INFO",
    argv: Sequence[str] | None = None,
) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``) as ``prog``'s command line and run
    ``command``; returns the exit status.

    Args:
        prog: ``python -m services.<package>``. name: the service, the prefix of an error.
        add_arguments: adds the command's flags to a parser.
        command: the ``bivla`` subcommand's function (parsed flags -> settings -> library call).
        log_level: default of ``--log-level``.
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(parser)
    parser.add_argument("--log-level", default=log_level, help=f"python log level ({log_level})")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format=LOG_FORMAT)
    try:
        return int(command(args) or 0)
    except BivlaError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
