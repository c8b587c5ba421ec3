"""Command-line flags that choose and reach the arms (:class:`ArmsSettings`, env
``BIVLA_ARMS_*``), shared by ``bivla robot`` and ``bivla arms``."""

from __future__ import annotations

import argparse
from pathlib import Path

from bivla.settings import load_settings
from services.arms.settings import BAUD_RATES, ArmsSettings


def add_port_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("dynamixel arms (defaults from BIVLA_ARMS_* env)")
    group.add_argument("--leader-port", metavar="DEV", help="serial device of the leader's U2D2")
    group.add_argument("--follower-port", metavar="DEV", help="the follower's U2D2")
    group.add_argument("--baud", type=int, choices=BAUD_RATES, help="bus bit/s (default 4000000)")
    group.add_argument(
        "--calibration", type=Path, metavar="JSON", help="calibration file (bivla arms calibrate)"
    )


def add_arm_arguments(parser: argparse.ArgumentParser) -> None:
    """``--arms sim|dynamixel`` and the port flags (``bivla robot``)."""
    parser.add_argument(
        "--arms",
        choices=("sim", "dynamixel"),
        help="the simulated arms (default) or two real OpenManipulator-X (docs/hardware.md)",
    )
    add_port_arguments(parser)


def arms_settings_from(args: argparse.Namespace) -> ArmsSettings:
    return load_settings(
        ArmsSettings,
        arms=getattr(args, "arms", None),
        leader_port=args.leader_port,
        follower_port=args.follower_port,
        baud=args.baud,
        calibration=args.calibration,
    )
