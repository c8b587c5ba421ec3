"""``bivla eval``: a policy's per-phase success on one task, N trials per condition, in-process
simulators in lockstep (no Zenoh), with 95 % intervals, a paper-style table, videos and joint
plots. See services/evaluation/evaluate.py for what is written where."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from services.evaluation.evaluate import EvalConfig, evaluate
from services.evaluation.report import report_markdown
from services.policy.runtime.names import RUNTIME_HELP, RUNTIMES
from services.simulator import gl


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval", help="evaluate a policy: per-phase success per condition", description=__doc__
    )
    p.add_argument("--policy", type=Path, required=True, help="checkpoint folder")
    p.add_argument("--task", required=True, help="two-target, two-source or three-ball")
    p.add_argument("--trials", type=int, default=10, help="trials per condition (paper: 10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (trial i: seed + i)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="worker processes, each with its own simulator (0: this process)",
    )
    p.add_argument(
        "--instruction-swap",
        action="store_true",
        help="give each condition the other condition's instruction",
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="sim seconds per trial (default: the task's, 20)",
    )
    p.add_argument("--videos", type=int, default=1, help="trials filmed per condition (mp4)")
    p.add_argument("--device", default="cpu", help="torch device of the policy")
    p.add_argument("--runtime", choices=RUNTIMES, default="auto", help=RUNTIME_HELP)  # fmt: skip
    p.add_argument("--batch", type=int, default=8, metavar="N",
                   help="trials each worker runs side by side, their chunk queries answered "
                   "in one forward pass (1: one at a time)")  # fmt: skip
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for eval.json, table.md, videos/, joints.png "
        "(default runs/eval/<policy>-<task>[-swap])",
    )
    p.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="OUT",
        help="where the JSON report goes (default OUT_DIR/eval.json; - for stdout)",
    )
    p.add_argument("--method", default=None, help="method name in the table (default: model id)")
    p.add_argument("--requery-s", type=float, default=None, metavar="S",
                   help="ask for the next chunk when fewer than S sim seconds of targets are "
                   "left (default: BIVLA_ROBOT_REQUERY_S or the robot's)")  # fmt: skip
    p.add_argument("--ensemble", action=argparse.BooleanOptionalAction, default=None,
                   help="ACT temporal ensembling of overlapping chunks (default: "
                   "BIVLA_ROBOT_ENSEMBLE or the robot's)")  # fmt: skip
    p.set_defaults(func=run)


def executor_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The chunk-executor settings given on the command line (unset ones left out)."""
    given = {"requery_s": args.requery_s, "ensemble": args.ensemble}
    return {name: value for name, value in given.items() if value is not None}


def interruptible() -> None:
    """Ctrl-C raises ``KeyboardInterrupt`` even when this process was started with SIGINT
    ignored (a shell's background job, some CI runners): Python only installs its handler when
    SIGINT is not ignored at start, and the evaluation's clean stop depends on it."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    interruptible()
    swap = "-swap" if args.instruction_swap else ""
    out = args.out or Path("runs") / "eval" / f"{args.policy.name}-{args.task}{swap}"
    to_stdout = args.json is not None and str(args.json) == "-"
    config = EvalConfig(
        policy=args.policy,
        task=args.task,
        out=out,
        trials=args.trials,
        seed=args.seed,
        workers=args.workers,
        instruction_swap=args.instruction_swap,
        time_limit=args.time_limit,
        videos=args.videos,
        device=args.device,
        runtime=args.runtime,
        batch=args.batch,
        json_path=None if to_stdout else args.json,
        method=args.method,
        executor=executor_overrides(args),
    )
    report = evaluate(config)
    if to_stdout:
        print(json.dumps(report, indent=1))
    else:
        print(report_markdown(report, args.method))
        print(f"report: {config.json_path or out / 'eval.json'}; media in {out}", file=sys.stderr)
    if report["failures"]:
        return 1
    return 0 if report["complete"] else 130
