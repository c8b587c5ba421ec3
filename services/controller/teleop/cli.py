"""``bivla teleop``: scripted teleoperation through the bilateral loop, with quality figures.

Heavy imports (numpy, mujoco) happen inside the command, so ``bivla --help`` stays fast.
"""

from __future__ import annotations

import argparse
from typing import Any

TASK_NAMES = ("two-target", "two-source", "three-ball")
CONDITIONS = ("up", "down")


def register(subparsers: Any) -> None:
    """Add the ``teleop`` command to the ``bivla`` CLI."""
    p = subparsers.add_parser(
        "teleop",
        help="scripted teleoperation through the 4-channel bilateral loop",
        description="A scripted operator pushes the leader through each task; the follower "
        "does it through the 1 kHz bilateral loop. Prints per-phase success and bilateral "
        "quality (theta_l - theta_f, tau_l + tau_f in contact, peak grasp reaction).",
    )
    p.add_argument("--task", nargs="+", default=["all"], help=f"{TASK_NAMES} or all")
    p.add_argument("--condition", nargs="+", default=["all"], help="up, down or all")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per task/condition")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--jobs", type=int, default=1, help="episodes run in parallel processes")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument(
        "--encoder-counts",
        type=int,
        metavar="N",
        help="quantise the encoders to N counts/rev (4096 on the XM430) with cut-offs for it",
    )
    p.add_argument(
        "--bench-loop",
        type=float,
        metavar="SECONDS",
        help="instead: run continuous teleoperation this long and print the loop figures",
    )
    p.add_argument(
        "--spin-ms",
        type=float,
        default=1.0,
        metavar="MS",
        help="realtime: busy-wait this long before each deadline (default 1 = never sleep: "
        "the loop owns a core; e.g. 0.3 shares the core but ticks after a sleep run slower)",
    )
    p.add_argument(
        "--fifo",
        type=int,
        metavar="PRIORITY",
        help="run under SCHED_FIFO at this priority (1-99; needs root or CAP_SYS_NICE)",
    )
    p.set_defaults(func=run)


def _expand(values: list[str], known: tuple[str, ...], what: str) -> list[str]:
    from bivla.errors import ConfigError

    out = list(known) if "all" in values else values
    for v in out:
        if v not in known:
            raise ConfigError(f"unknown {what} {v!r}; known: {', '.join(known)} or all")
    return out


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bivla teleop``; 0 when every pair reached 95% success."""
    from services.controller.runtime.looptimer import set_fifo_priority
    from services.controller.teleop import report

    if args.fifo is not None:
        set_fifo_priority(args.fifo)
    if args.bench_loop is not None:
        return report.bench(args.bench_loop, args.clock, args.json, args.spin_ms * 1e-3)
    jobs = [
        (t, c, s)
        for t in _expand(args.task, TASK_NAMES, "task")
        for c in _expand(args.condition, CONDITIONS, "condition")
        for s in range(args.first_seed, args.first_seed + args.seeds)
    ]
    return report.teleop(jobs, args.clock, max(1, args.jobs), args.json, args.encoder_counts)
