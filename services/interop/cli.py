"""``bivla export mcap`` and ``bivla view``: our recordings in Foxglove and in Rerun."""

from __future__ import annotations

import argparse
from pathlib import Path

FOXGLOVE_SUFFIX = ".foxglove.mcap"


def default_target(source: Path) -> Path:
    """``raw/ep.mcap`` -> ``raw/ep.foxglove.mcap`` (any ``.mcap``-ending suffix is replaced)."""
    return source.with_name(source.name.split(".")[0] + FOXGLOVE_SUFFIX)


def _export_mcap(args: argparse.Namespace) -> int:
    from services.interop.errors import InteropError
    from services.interop.foxglove_mcap import convert

    if args.out is not None and len(args.logs) > 1:
        raise InteropError("--out takes one log; give several logs without --out")
    for source in args.logs:
        result = convert(source, args.out or default_target(source))
        counts = ", ".join(f"{topic} {n}" for topic, n in sorted(result.topics.items()))
        cut = "" if result.complete else " (source truncated: converted up to its last chunk)"
        print(f"wrote {result.path}: {counts}; skipped {result.skipped}{cut}")
    return 0


def _view(args: argparse.Namespace) -> int:
    from services.interop.episode_source import from_dataset, from_raw_log
    from services.interop.rerun_view import view

    path: Path = args.path
    streams = from_dataset(path, args.episode) if path.is_dir() else from_raw_log(path)
    written = view(streams, args.save)
    if written is not None:
        print(f"wrote {written}: episode {streams.name}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser("export", help="convert recordings for other tools")
    formats = export.add_subparsers(dest="export_format", required=True, metavar="FORMAT")
    mcap = formats.add_parser(
        "mcap",
        help="raw episode log -> MCAP with Foxglove schemas (joints, images, logs)",
        description="Convert raw episode logs (ROOT/raw/<id>.mcap) into MCAP files whose "
        "channels are protobuf with Foxglove schemas, for Foxglove and any MCAP reader.",
    )
    mcap.add_argument("logs", nargs="+", type=Path, metavar="RAW.mcap")
    mcap.add_argument("--out", type=Path, help=f"output file (default <id>{FOXGLOVE_SUFFIX})")
    mcap.set_defaults(func=_export_mcap)
    view = sub.add_parser(
        "view",
        help="open an episode (raw log or dataset episode) in Rerun",
        description="Show one episode in Rerun: joints as time series, both cameras, events. "
        "PATH is a raw log (.mcap) or a dataset folder (with --episode).",
    )
    view.add_argument("path", type=Path, metavar="EPISODE.mcap|DATASET")
    view.add_argument("--episode", type=int, default=0, help="dataset episode index (default 0)")
    view.add_argument("--save", type=Path, metavar="FILE.rrd", help="write a .rrd file instead")
    view.set_defaults(func=_view)
