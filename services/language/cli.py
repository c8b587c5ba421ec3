"""``bivla embed`` and ``bivla language serve`` (also ``python -m services.language``).

torch, transformers and zenoh are imported inside the command functions, so ``bivla --help``
stays fast.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.errors import BivlaError
from bivla.settings import load_settings
from services.language.encoders.base import ENCODERS
from services.language.settings import LanguageSettings
from services.language.validation import TextLimits, check_texts

_ENCODER_HELP = "; ".join(f"{s.name}: {s.summary}" for s in ENCODERS.values())
SERVE_DESCRIPTION = (
    "Run the language service: queryable bivla/language/embed (EmbedRequest -> EmbedReply), "
    "the one place instructions are embedded (the gateway and the robot ask it). "
    "The encoder is loaded and warmed up before "
    "the liveliness token bivla/alive/language/<id> appears. Settings come from BIVLA_LANGUAGE_* "
    "(ENCODER, MODEL, ALLOW_DOWNLOAD, CACHE_SIZE, MAX_TEXTS, MAX_CHARS, TORCH_THREADS, DEVICE) "
    "and BIVLA_ZENOH_*; flags override them. Stops cleanly on Ctrl-C / SIGTERM. "
    "Same as `python -m services.language`."
)


def add_language_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags overriding :class:`LanguageSettings` (unset flags fall through to the env)."""
    group = parser.add_argument_group("encoder (defaults from BIVLA_LANGUAGE_* env)")
    group.add_argument("--encoder", choices=sorted(ENCODERS), help=_ENCODER_HELP)
    group.add_argument("--model", help="hub id (found in the HF cache) or folder of the weights")
    group.add_argument(
        "--allow-download",
        action="store_const",
        const=True,
        help="download missing hub weights (needs internet; off by default)",
    )
    group.add_argument("--torch-threads", type=int, help="torch CPU threads (default 1)")
    group.add_argument("--device", help="torch device, e.g. cpu or cuda (default cpu)")


def add_service_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("service limits (defaults from BIVLA_LANGUAGE_* env)")
    group.add_argument("--cache-size", type=int, help="embeddings kept in the LRU cache")
    group.add_argument("--max-texts", type=int, help="most texts per request (default 64)")
    group.add_argument("--max-chars", type=int, help="longest text, characters (default 512)")


def language_settings_from(args: argparse.Namespace) -> LanguageSettings:
    fields = ("encoder", "model", "allow_download", "torch_threads", "device")
    fields += ("cache_size", "max_texts", "max_chars")
    return load_settings(LanguageSettings, **{f: getattr(args, f, None) for f in fields})


def build_serve_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    add_language_arguments(parser)
    add_service_arguments(parser)
    add_bus_arguments(parser)
    parser.set_defaults(func=serve_command)
    return parser


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``embed`` and ``language serve``."""
    embed = sub.add_parser(
        "embed",
        help="embed texts (locally, or through the language service)",
        description="Print the L2-normalised embedding of each TEXT and the encoder used. "
        "Locally by default (no service needed); --via-service asks bivla/language/embed. "
        "--similarity A B prints their cosine.",
    )
    embed.add_argument("texts", nargs="+", metavar="TEXT")
    embed.add_argument("--json", action="store_true", help="print one JSON document")
    embed.add_argument("--similarity", action="store_true", help="cosine of exactly 2 texts")
    embed.add_argument(
        "--via-service", action="store_true", help="ask the running service over Zenoh"
    )
    embed.add_argument("--timeout", type=float, default=10.0, help="query timeout, s")
    add_language_arguments(embed)
    add_bus_arguments(embed)
    embed.set_defaults(func=embed_command)

    language = sub.add_parser("language", help="the language service")
    commands = language.add_subparsers(dest="language_command", required=True, metavar="COMMAND")
    serve = commands.add_parser(
        "serve", help="run the language service", description=SERVE_DESCRIPTION
    )
    build_serve_parser(serve)


def serve_command(args: argparse.Namespace) -> int:
    from bivla.lifecycle import shutdown_on_signals, skip_final_collection
    from services.language.main import serve

    settings = language_settings_from(args)
    bus = bus_settings_from(args)
    with shutdown_on_signals() as stop:
        serve(settings, bus, stop)
    skip_final_collection()
    return 0


def _embed_locally(args: argparse.Namespace, texts: list[str]) -> dict[str, Any]:
    from services.language.main import build_service

    service = build_service(language_settings_from(args))
    vectors, compute_ms = service.embed_texts(texts)
    encoder = service.encoder
    return {
        "encoder": encoder.name,
        "model": encoder.model,
        "dim": encoder.dim,
        "compute_ms": compute_ms,
        "vectors": vectors,
        "via": "local",
    }


def _embed_via_service(args: argparse.Namespace, texts: list[str]) -> dict[str, Any]:
    from bivla import keys
    from bivla.bus import open_session, request
    from bivla.messages import EmbedReply, EmbedRequest

    with open_session(bus_settings_from(args)) as session:
        reply = request(
            session,
            keys.LANGUAGE_EMBED,
            EmbedRequest(texts=texts),
            EmbedReply,
            timeout=args.timeout,
        )
    return {
        "encoder": reply.encoder,
        "model": None,
        "dim": reply.dim,
        "compute_ms": reply.compute_ms,
        "vectors": reply.vectors,
        "via": "service",
    }


def embed_command(args: argparse.Namespace) -> int:
    if args.similarity and len(args.texts) != 2:
        raise BivlaError(f"--similarity needs exactly 2 texts, got {len(args.texts)}")
    texts = check_texts(args.texts, TextLimits(max_texts=4096, max_chars=100_000))
    result = (_embed_via_service if args.via_service else _embed_locally)(args, texts)
    vectors: np.ndarray = result.pop("vectors")
    if args.similarity:
        result["cosine"] = float(vectors[0] @ vectors[1])
    if args.json:
        result["texts"] = texts
        if not args.similarity:
            result["vectors"] = [[round(float(v), 7) for v in row] for row in vectors]
        print(json.dumps(result))
    else:
        print(_describe(result, texts, vectors, args.similarity))
    return 0


def _describe(result: dict[str, Any], texts: Sequence[str], vectors: np.ndarray, sim: bool) -> str:
    model = f", {result['model']}" if result["model"] else ""
    head = f"encoder {result['encoder']}{model}, {result['dim']}-d, via {result['via']}"
    if sim:
        return f"{head}\ncosine({texts[0]!r}, {texts[1]!r}) = {result['cosine']:.4f}"
    rows = [
        f"{text!r}: [{', '.join(f'{v:+.4f}' for v in row[:6])}, ...] norm {np.linalg.norm(row):.3f}"
        for text, row in zip(texts, vectors, strict=True)
    ]
    return "\n".join([head, *rows])
