"""``bivla policy serve``: run the policy server on the Zenoh network."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from services.policy.main import add_arguments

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
    serve.set_defaults(func=_serve)


def _serve(args: argparse.Namespace) -> int:
    from services.policy.main import serve

    return serve(args)
