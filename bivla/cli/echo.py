"""``bivla echo KEY_EXPR``: print every message on a key (wildcards allowed), decoded."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from typing import Any

from bivla.bus import BusSettings, Raw, Received, Subscription, open_session
from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.errors import DecodeError
from bivla.lifecycle import shutdown_on_signals
from bivla.messages.plain import to_plain


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "echo",
        help="print the messages published on a key expression",
        description="Subscribe to KEY_EXPR (e.g. 'bivla/**', 'bivla/omx0/events') and print one "
        "line per message. Undecodable payloads are shown as such.",
    )
    parser.add_argument("key_expr", metavar="KEY_EXPR", help="key expression, wildcards allowed")
    parser.add_argument("--count", type=int, default=0, help="stop after N messages (0: never)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line, full arrays")
    parser.add_argument(
        "--timeout", type=float, default=0.0, help="stop after S seconds (0: never)"
    )
    add_bus_arguments(parser)
    parser.set_defaults(func=run)


class Printer:
    """Formats received messages, counts them, and signals when ``count`` is reached."""

    def __init__(self, as_json: bool, count: int, done: threading.Event) -> None:
        self.as_json = as_json
        self.count = count
        self.done = done
        self.printed = 0
        self._lock = threading.Lock()

    def message(self, received: Received) -> None:
        limit = None if self.as_json else 6
        data = to_plain(received.message, max_values=limit)
        self._emit(received.key, received.message.TYPE, received.received_at, data)

    def malformed(self, raw: Raw, error: DecodeError) -> None:
        data = {"undecodable": str(error), "bytes": len(raw.payload)}
        self._emit(raw.key, None, raw.received_at, data)

    def _emit(self, key: str, kind: str | None, at: float, data: dict[str, Any]) -> None:
        with self._lock:
            if self.done.is_set():
                return
            if self.as_json:
                line = json.dumps({"key": key, "type": kind, "received_at": at, "data": data})
            else:
                line = f"{key} [{kind or 'UNDECODABLE'}] {json.dumps(data, separators=(',', ':'))}"
            print(line, flush=True)
            self.printed += 1
            if self.count and self.printed >= self.count:
                self.done.set()


def run(args: argparse.Namespace) -> int:
    settings: BusSettings = bus_settings_from(args)
    with shutdown_on_signals() as stop, open_session(settings) as session:
        printer = Printer(args.json, args.count, stop)
        with Subscription(
            session, args.key_expr, printer.message, on_malformed=printer.malformed, name="echo"
        ):
            stop.wait(args.timeout or None)
    sys.stdout.flush()
    return 0
