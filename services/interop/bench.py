"""``bivla bench mcap-export RAW.mcap``: a Foxglove MCAP written by the recorder or converted after.

Reads the raw log once, then times, over all its messages: the recorder's write today (the
msgpack bytes as received, :class:`~services.recorder.recording.rawlog.EpisodeLog`), the same
messages built and written as Foxglove protobuf (what the recorder would add per message if it wrote
Foxglove directly), and ``bivla export mcap`` end to end (read, decode, convert, write). Prints
sizes (bytes), times (s) and the episode's simulated duration (s).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any


def register(targets: argparse._SubParsersAction) -> None:
    p = targets.add_parser("mcap-export", help="Foxglove MCAP: recorder-direct vs export cost")
    p.add_argument("raw", type=Path, help="a raw episode log (ROOT/raw/<id>.mcap)")
    p.set_defaults(func=run)


def measure(raw: Path, folder: Path) -> dict[str, Any]:
    from mcap_protobuf.writer import Writer

    from bivla.codec import decode
    from services.interop.foxglove_mcap import convert, foxglove_messages
    from services.recorder.recording.rawlog import EpisodeLog, read_log

    logged, _ = read_log(raw)
    decoded = [(m, decode(m.payload)) for m in logged]
    start = time.perf_counter()
    log = EpisodeLog(folder, "passthrough")
    for m in logged:
        log.write(m.topic, m.message_type, m.payload, m.log_time, m.publish_time)
    passthrough = log.close(complete=True)
    raw_s = time.perf_counter() - start
    start = time.perf_counter()
    direct = folder / "direct.mcap"
    with open(direct, "wb") as handle:
        writer = Writer(handle, chunk_size=256 * 1024)
        for m, message in decoded:
            for topic, proto in foxglove_messages(m.topic, message):
                writer.write_message(topic, proto, m.publish_time, m.publish_time)
        writer.finish()
    direct_s = time.perf_counter() - start
    start = time.perf_counter()
    converted = convert(raw, folder / "export.mcap")
    export_s = time.perf_counter() - start
    times = [m.publish_time for m in logged]
    return {
        "messages": len(logged),
        "episode_sim_s": round((max(times) - min(times)) / 1e9, 3),
        "raw_bytes": passthrough.stat().st_size,
        "foxglove_bytes": converted.path.stat().st_size,
        "recorder_write_raw_s": round(raw_s, 3),
        "recorder_write_foxglove_s": round(direct_s, 3),
        "export_s": round(export_s, 3),
    }


def run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as folder:
        print(json.dumps(measure(args.raw, Path(folder)), indent=2))
    return 0
