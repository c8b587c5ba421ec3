"""``bivla compose``: print (or ``--write``) docker-compose.yml from the one topology."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "compose", help="print docker-compose.yml generated from the topology", description=__doc__
    )
    parser.add_argument("--write", type=Path, metavar="FILE", help="write it to FILE instead")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from bivla.deploy.compose import compose_yaml

    text = compose_yaml()
    if args.write:
        args.write.write_text(text)
    else:
        print(text, end="")
    return 0
