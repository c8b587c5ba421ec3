"""``bivla arms``: bring-up of the real arms (check, calibrate, bench) and the bus emulator.

Heavy imports happen inside the commands, so ``bivla --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from services.arms.arm_args import add_port_arguments, arms_settings_from


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "arms", help="real OpenManipulator-X arms: check, calibrate, bench, emulate"
    )
    commands = parser.add_subparsers(dest="arms_command", required=True, metavar="ACTION")
    check = commands.add_parser(
        "check", help="ping every ID, read models and limits, say what is wrong (exit 1: wrong)"
    )
    add_port_arguments(check)
    check.set_defaults(func=_check)
    calibrate = commands.add_parser("calibrate", help="measure the zero pose, save the file")
    add_port_arguments(calibrate)
    calibrate.add_argument("--out", type=Path, required=True, metavar="JSON")
    calibrate.set_defaults(func=_calibrate)
    bench = commands.add_parser(
        "bench", help="loop rate of sync read + sync write on both buses (torque off)"
    )
    add_port_arguments(bench)
    bench.add_argument("--ticks", type=int, default=2000)
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=_bench)
    emulate = commands.add_parser(
        "emulate", help="two emulated arms on pseudo-terminals, until Ctrl-C (no hardware)"
    )
    emulate.add_argument("--baud", type=int, default=None, help="default BIVLA_ARMS_BAUD")
    emulate.add_argument(
        "--calibration-out", type=Path, metavar="JSON", help="write a matching calibration"
    )
    emulate.set_defaults(func=_emulate)


def _check(args: argparse.Namespace) -> int:
    from services.arms.bringup.check import check_arm, format_report

    settings = arms_settings_from(args)
    problems: list[str] = []
    for arm in ("leader", "follower"):
        reports, found = check_arm(settings, arm)
        if reports:
            print(format_report(reports))
        problems += found
    for problem in problems:
        print(f"problem: {problem}")
    print("all motors answer as expected" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


def _calibrate(args: argparse.Namespace) -> int:
    from services.arms.bringup.calibrate import calibrate

    def wait(instruction: str) -> None:
        print(instruction, "Press Enter when done.", flush=True)
        sys.stdin.readline()

    for warning in calibrate(arms_settings_from(args), args.out, wait):
        print(f"warning: {warning}")
    print(f"saved {args.out}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from services.arms.bringup.busrate import bench

    figures = bench(arms_settings_from(args), max(1, args.ticks))
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(
        f"{figures['ticks']} ticks (sync read + sync write, both arms): "
        f"{figures['rate_hz']:.0f} Hz, median {figures['tick_median_ms']:.3f} ms, p99 "
        f"{figures['tick_p99_ms']:.3f} ms; the wire alone allows "
        f"{figures['wire_limited_rate_hz']:.0f} Hz at {figures['baud']} bit/s"
    )
    return 0


def _emulate(args: argparse.Namespace) -> int:
    from bivla.lifecycle import shutdown_on_signals
    from services.arms.emulator.bus import emulated_pair

    settings = arms_settings_from(
        argparse.Namespace(leader_port=None, follower_port=None, baud=args.baud, calibration=None)
    )
    with shutdown_on_signals() as stop, emulated_pair(settings, args.calibration_out) as pair:
        leader, follower = pair
        print(f"--leader-port {leader.path} --follower-port {follower.path}", flush=True)
        stop.wait()
    return 0
