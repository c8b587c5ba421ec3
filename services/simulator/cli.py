"""``bivla sim``: ``check``, ``scripted`` and ``snapshot`` commands for the simulated workcell.

Heavy modules (mujoco, the simulator) are imported inside the command functions so
``bivla --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from bivla.errors import ConfigError
from services.simulator import gl

TASK_NAMES = ("two-target", "two-source", "three-ball")
CONDITIONS = ("up", "down")


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``sim`` command and its subcommands."""
    sim = subparsers.add_parser("sim", help="simulated OpenManipulator-X workcell")
    sub = sim.add_subparsers(dest="sim_command", required=True, metavar="SUBCOMMAND")

    check = sub.add_parser("check", help="compile and step every scene, time rendering and physics")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument(
        "--policy-size",
        type=_size,
        default=(96, 128),
        metavar="HxW",
        help="policy image size, height x width px (default 96x128)",
    )
    check.add_argument("--frames", type=int, default=30, help="frames to average render time over")
    check.set_defaults(func=_check)

    scripted = sub.add_parser("scripted", help="scripted follower pick-and-place over seeds")
    scripted.add_argument("--task", choices=(*TASK_NAMES, "all"), default="all")
    scripted.add_argument("--condition", choices=(*CONDITIONS, "all"), default="all")
    scripted.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    scripted.add_argument("--first-seed", type=int, default=0)
    scripted.add_argument(
        "--human", action="store_true", help="per-seed human-like timing and pose variation"
    )
    scripted.add_argument("--json", action="store_true", help="print the results as JSON")
    scripted.set_defaults(func=_scripted)

    snapshot = sub.add_parser("snapshot", help="PNG of both cameras after a reset")
    snapshot.add_argument("--task", choices=TASK_NAMES, required=True)
    snapshot.add_argument("--condition", choices=CONDITIONS, default="up")
    snapshot.add_argument("--seed", type=int, default=0)
    snapshot.add_argument(
        "--size",
        type=_size,
        default=(360, 640),
        metavar="HxW",
        help="image size, height x width px (default 360x640)",
    )
    snapshot.add_argument(
        "--at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="instead of the reset scene, run the scripted demo to this sim time",
    )
    snapshot.add_argument("--out", type=Path, required=True, help="output folder")
    snapshot.set_defaults(func=_snapshot)


def _size(text: str) -> tuple[int, int]:
    try:
        height, width = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HxW, e.g. 96x128, got {text!r}") from None
    if height <= 0 or width <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    return height, width


def _check(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from services.simulator.check import CheckOptions, run_check

    report = run_check(CheckOptions(policy_size=args.policy_size, frames=args.frames))
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_check(report)
    return 0 if report["ok"] else 1


def _print_check(report: dict[str, Any]) -> None:
    print(f"mujoco {report['mujoco']}, MUJOCO_GL={report['gl']}")
    for name, scene in report["scenes"].items():
        state = "ok" if scene["ok"] else f"FAILED: {scene['error']}"
        print(f"  scene {name:<11} {state}")
    for label, times in report["render_ms"].items():
        height, width = times["size"]
        print(
            f"  render {label:<6} {width}x{height}: overhead {times['overhead']:.2f} ms, "
            f"gripper {times['gripper']:.2f} ms a frame"
        )
    for key, value in report["speed"].items():
        print(f"  {key}: {value}")


def _scripted(args: argparse.Namespace) -> int:
    from services.simulator.planner import Variation
    from services.simulator.scripted import run_trial

    if args.seeds <= 0:
        raise ConfigError(f"--seeds must be positive, got {args.seeds}")
    tasks = TASK_NAMES if args.task == "all" else (args.task,)
    conditions = CONDITIONS if args.condition == "all" else (args.condition,)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    rows = []
    for task in tasks:
        for condition in conditions:
            trials = [
                run_trial(
                    task, condition, seed, variation=Variation.human(seed) if args.human else None
                )
                for seed in seeds
            ]
            rows.append(_summary(task, condition, trials))
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        _print_scripted(rows)
    return 0


def _summary(task: str, condition: str, trials: list[Any]) -> dict[str, Any]:
    n = len(trials)
    per_seed = [
        {
            "seed": t.seed,
            "outcome": str(t.outcome),
            "phases": {str(p): (None if s is None else round(s, 3)) for p, s in t.phases.items()},
        }
        for t in trials
    ]
    rates = {str(p): sum(t.phases[p] is not None for t in trials) / n for p in trials[0].phases}
    rates["success"] = sum(str(t.outcome) == "success" for t in trials) / n
    return {"task": task, "condition": condition, "seeds": n, "rates": rates, "trials": per_seed}


def _print_scripted(rows: list[dict[str, Any]]) -> None:
    print(
        f"{'task':<11} {'cond':<5} {'seeds':>5} {'pick':>6} {'move':>6} {'place':>6} {'success':>8}"
    )
    for row in rows:
        r = row["rates"]
        print(
            f"{row['task']:<11} {row['condition']:<5} {row['seeds']:>5} {r['pick']:>6.0%} "
            f"{r['move']:>6.0%} {r['place']:>6.0%} {r['success']:>8.0%}"
        )
    for row in rows:
        outcomes = " ".join(f"{t['seed']}:{t['outcome']}" for t in row["trials"])
        print(f"{row['task']} {row['condition']}: {outcomes}")


def _snapshot(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from services.simulator.cameras import Cameras
    from services.simulator.scripted import run_trial
    from services.simulator.tasks import make_task
    from services.simulator.workcell import Workcell

    task = make_task(args.task)
    cell = Workcell.for_layout(task.layout)
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "" if args.at is None else f"_t{round(args.at * 1000)}ms"
    stem = f"{args.task}_{args.condition}{suffix}"
    with Cameras(cell, args.size) as cameras:
        if args.at is None:
            task.reset(cell, args.condition, args.seed)
            _write_images(cameras, args.out, stem)
            return 0
        taken: list[bool] = []

        def shoot(tick_cell: Workcell) -> None:
            if not taken and tick_cell.time >= args.at:
                taken.append(True)
                _write_images(cameras, args.out, stem)

        run_trial(args.task, args.condition, args.seed, workcell=cell, on_tick=shoot)
    if not taken:
        raise ConfigError(f"--at {args.at} s is after the end of the scripted demo")
    return 0


def _write_images(cameras: Any, out: Path, stem: str) -> None:
    import cv2

    for role, image in cameras.render_all().items():
        path = out / f"{stem}_{role}.png"
        if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
            raise ConfigError(f"could not write {path}")
        print(path)
