"""``bivla collect``: drive the robot through scripted-operator demonstrations and keep the
successful ones in a dataset of their own (``--out``; raw logs in ``--out/raw``). Flags ->
:func:`services.recorder.collection.collector.run_collection`."""

from __future__ import annotations

import argparse
from pathlib import Path

from bivla import keys
from bivla.bus import BusSettings
from bivla.settings import load_settings
from services.simulator import gl


def _run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from services.recorder.collection.collector import (
        run_collection,  # zenoh and the recorder: not for --help
    )

    tasks = [t.strip() for t in ",".join(args.task).split(",") if t.strip()]
    report = run_collection(
        load_settings(BusSettings),
        args.robot,
        tasks,
        args.per_condition,
        Path(args.out),
        args.seed,
        args.timeout,
        progress=not args.no_progress,
    )
    print(report.summary())
    print(f"dataset: {args.out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "collect", help="collect successful scripted-operator demonstrations into a dataset"
    )
    parser.add_argument(
        "--task",
        action="append",
        required=True,
        help="task name; repeat or comma-separate for Mix (two-target,two-source)",
    )
    parser.add_argument(
        "--per-condition",
        type=int,
        required=True,
        help="successful demos per condition (Up and Down); the paper uses 3, Mix 1",
    )
    parser.add_argument("--out", required=True, help="dataset folder to write")
    parser.add_argument("--seed", type=int, default=0, help="first scene seed")
    parser.add_argument("--robot", default=keys.DEFAULT_ROBOT)
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="wall seconds to wait for one episode's outcome",
    )
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(func=_run)
