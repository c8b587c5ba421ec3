"""``bivla robot``: run the robot service (simulator + 1 kHz bilateral controller)."""

from __future__ import annotations

import argparse
from pathlib import Path

from bivla.cli.bus_args import add_bus_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", help="robot id (default omx0; env BIVLA_ROBOT_ROBOT)")
    parser.add_argument(
        "--clock",
        choices=("realtime", "lockstep"),
        help="realtime 1 kHz, or lockstep episodes (env BIVLA_ROBOT_CLOCK)",
    )
    parser.add_argument("--task", help="scene loaded at start (default two-target)")
    parser.add_argument("--condition", help="condition of that scene (default up)")
    parser.add_argument("--seed", type=int, help="seed of that scene (default 0)")
    parser.add_argument(
        "--stats-out",
        type=Path,
        metavar="JSON",
        help="at exit, write loop timing, publishing and chunk figures here",
    )
    add_bus_arguments(parser)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "robot",
        help="run the robot service (MuJoCo workcell + 1 kHz bilateral control) on Zenoh",
        description="Run the robot service: publishes bivla/{robot}/joints (1 kHz), cameras, "
        "events; serves bivla/{robot}/control/*. Settings from BIVLA_ROBOT_* env and flags.",
    )
    add_arguments(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from services.controller.robot.main import serve

    return serve(args)
