"""``bivla topics``: every key expression of the system, from the core definitions."""

from __future__ import annotations

import argparse
import json
from typing import Any

from bivla.keys import TOPICS, KeySpec

MARKDOWN_HEADER = (
    "| key | kind | payload (wire `type`) | from | to | rate | what |\n"
    "|---|---|---|---|---|---|---|"
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "topics",
        help="list every key expression, its kind, message type, publisher and subscribers",
        description="List every key expression of the system (from bivla.keys).",
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON")
    out.add_argument("--markdown", action="store_true", help="print the README's markdown table")
    out.add_argument(
        "--wire", action="store_true", help="print docs/wire.md: every message's tag and fields"
    )
    parser.set_defaults(func=run)


def spec_to_dict(spec: KeySpec) -> dict[str, Any]:
    return {
        "key": spec.template,
        "kind": spec.kind.value,
        "message": spec.message.__name__ if spec.message else None,
        "reply": spec.reply.__name__ if spec.reply else None,
        "publisher": spec.publisher,
        "subscribers": list(spec.subscribers),
        "rate": spec.rate,
        "description": spec.description,
    }


def wire_payload(spec: KeySpec) -> str:
    """The payload as wire tags: ``control_request -> control_reply``."""

    def tag(t: type | None) -> str:
        return "-" if t is None else f"`{t.TYPE}`"

    return tag(spec.message) if spec.reply is None else f"{tag(spec.message)} -> {tag(spec.reply)}"


def markdown_table() -> str:
    """The topics table as markdown (kept in the README; a test checks they agree)."""
    rows = [
        f"| `{s.template}` | {s.kind.value} | {wire_payload(s)} | {s.publisher} | "
        f"{', '.join(s.subscribers)} | {s.rate} | {s.description} |"
        for s in TOPICS
    ]
    return "\n".join([MARKDOWN_HEADER, *rows])


def run(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps([spec_to_dict(s) for s in TOPICS], indent=2))
    elif args.markdown:
        print(markdown_table())
    elif args.wire:
        from bivla.wire_docs import wire_reference

        print(wire_reference(), end="")
    else:
        width = max(len(s.template) for s in TOPICS)
        for s in TOPICS:
            to = ", ".join(s.subscribers)
            print(
                f"{s.template:<{width}}  {s.kind.value:<10}  {s.payload:<30}  {s.publisher} -> {to}"
            )
    return 0
