"""``python -m services.recorder``: record every episode (settings from ``BIVLA_RECORDER_*``
and ``BIVLA_ZENOH_*``; ``--root`` and ``--robot`` override; ``--log-level``, default INFO)."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from bivla.bus import BusSettings
from bivla.cli.standalone import run_main
from bivla.settings import load_settings
from services.recorder.recording.main import run
from services.recorder.recording.settings import RecorderSettings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--root", help="output folder (BIVLA_RECORDER_ROOT)")
    parser.add_argument("--robot", help="robot id (BIVLA_RECORDER_ROBOT)")


def record(args: argparse.Namespace) -> None:
    settings = load_settings(RecorderSettings, root=args.root, robot=args.robot)
    if not run(settings, load_settings(BusSettings)):
        # The writer thread is inside pyarrow or PyAV: letting the interpreter finalise under
        # it can abort the process (PyGILState_Release, exit -6). Its episode is rebuilt from
        # the raw log at the next start, so leave now.
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


if __name__ == "__main__":
    description = "Record every episode: MCAP + dataset."
    sys.exit(
        run_main("python -m services.recorder", "recorder", description, add_arguments, record)
    )
