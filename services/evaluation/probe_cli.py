"""``bivla probe``: one lockstep trial driven by the policy under its instruction; at every
chunk query the same observation is also answered under the other instructions (never
executed), and the gap between the chunks is reported. Shows whether, and when, the
instruction changes what the policy does. See services/evaluation/probe.py."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from bivla.joints import JOINT_NAMES
from services.simulator import gl


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "probe", help="closed-loop language probe: the chunk under other instructions",
        description=__doc__,
    )  # fmt: skip
    p.add_argument("--policy", type=Path, required=True, help="checkpoint folder (bi-vla)")
    p.add_argument("--task", required=True, help="two-target, two-source or three-ball")
    p.add_argument("--condition", required=True, help="up or down (the scene and its instruction)")
    p.add_argument("--seed", type=int, default=0, help="scene seed")
    p.add_argument("--instruction", action="append", default=None, metavar="TEXT",
                   help="an alternative instruction (repeat; default: the task's other "
                   "conditions' instructions)")  # fmt: skip
    p.add_argument("--time-limit", type=float, default=None, help="sim s (default: the task's)")
    p.add_argument("--joint", default="joint1", choices=JOINT_NAMES,
                   help="joint shown in the table (default joint1, the base yaw)")  # fmt: skip
    p.add_argument("--every", type=int, default=3, help="table: every N-th query (JSON: all)")
    p.add_argument("--device", default="cpu", help="torch device of the policy")
    p.add_argument("--json", type=Path, default=None, metavar="OUT",
                   help="write the JSON report to OUT (- for stdout)")  # fmt: skip
    p.set_defaults(func=run)


def probe(args: argparse.Namespace) -> dict[str, Any]:
    """Run the probed trial; the JSON report."""
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from services.evaluation.probe import ProbingPolicy, alternative_embeddings, probe_report
    from services.evaluation.trials.instructions import embed
    from services.evaluation.trials.results import TrialSpec
    from services.evaluation.trials.trial import TrialRunner
    from services.policy.inference import Policy
    from services.simulator.tasks import make_task

    task = make_task(args.task)
    driving = task.instruction(args.condition)  # also rejects an unknown condition
    others = args.instruction or [task.instruction(c) for c in task.conditions]
    policy = Policy.load(args.policy, args.device)
    probing = ProbingPolicy(policy, alternative_embeddings(policy.encoder, driving, others, embed))
    runner = TrialRunner(probing, args.task, time_limit=args.time_limit)
    try:
        result = runner.run(TrialSpec(args.condition, args.seed, driving))
    finally:
        runner.close()
    return {
        "policy": str(args.policy), "model_id": policy.model_id, "task": args.task,
        "condition": args.condition, "seed": args.seed, "instruction": driving,
        "outcome": result.outcome, "phases": result.phases,
        **probe_report(probing.queries, driving),
    }  # fmt: skip


def table(report: dict[str, Any], joint: str, every: int) -> str:
    """The report as text: ``joint`` per query (every ``every``-th) and the gap summary."""
    j = report["joints"].index(joint)
    texts = list(report["queries"][0]["chunk_end"]) if report["queries"] else []
    head = f"{'t [s]':>6}  {'follower':>9}  " + "  ".join(f"{t!r:>26}" for t in texts)
    lines = [f"{joint} (rad; gripper m): follower now, and each instruction's chunk end", head]
    for q in report["queries"][::every]:
        ends = "  ".join(f"{q['chunk_end'][t][j]:>+26.3f}" for t in texts)
        lines.append(f"{q['time']:>6.2f}  {q['follower'][j]:>+9.3f}  {ends}")
    for other, gap in report["gaps"].items():
        pairs = zip(report["joints"], gap["median"], gap["max"], strict=True)
        per_joint = ", ".join(f"{n} {m:.3f}/{x:.3f}" for n, m, x in pairs)
        lines.append(f"gap to {other!r} (largest over each chunk; median/max over queries): "
                     f"{per_joint}")  # fmt: skip
    lines.append(f"outcome: {report['outcome']} {sorted(report['phases'])}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.every < 1:
        print(f"bivla probe: --every must be >= 1, got {args.every}", file=sys.stderr)
        return 2
    report = probe(args)
    if args.json is not None:
        text = json.dumps(report, indent=1)
        if str(args.json) == "-":
            print(text)
            return 0
        args.json.write_text(text + "\n")
    print(table(report, args.joint, args.every))
    return 0
