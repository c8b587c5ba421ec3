"""``bivla robot`` / ``python -m services.controller``: run the robot service (simulator + 1 kHz
bilateral controller). Flags -> :class:`RobotSettings` -> :func:`~.main.serve`."""

from __future__ import annotations

import argparse
from pathlib import Path

from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from bivla.settings import load_settings
from services.arms.arm_args import add_arm_arguments, arms_settings_from
from services.controller.robot.settings import RobotSettings
from services.simulator import gl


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
    add_arm_arguments(parser)
    add_bus_arguments(parser)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "robot",
        help="run the robot service (MuJoCo workcell + 1 kHz bilateral control) on Zenoh",
        description="Run the robot service: publishes bivla/{robot}/joints (1 kHz), cameras, "
        "events; serves bivla/{robot}/control/*. Settings from BIVLA_ROBOT_* env and flags.",
    )
    add_arguments(parser)
    parser.set_defaults(func=run)


def settings_from(args: argparse.Namespace) -> RobotSettings:
    """The robot's settings: ``BIVLA_ROBOT_*`` from the environment, the flags given over them."""
    return load_settings(
        RobotSettings,
        robot=args.robot,
        clock=args.clock,
        task=args.task,
        condition=args.condition,
        seed=args.seed,
    )


def run(args: argparse.Namespace) -> int:
    """``bivla robot`` and ``python -m services.controller``: flags -> settings -> serve."""
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from services.controller.robot.main import serve  # the simulator and zenoh: not for --help

    return serve(
        settings_from(args), bus_settings_from(args), args.stats_out, arms_settings_from(args)
    )
