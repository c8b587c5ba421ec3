"""``bivla bench eval``: evaluation throughput of the previous mode and the current one, in one run.

Both modes run the same trials (``--trials`` in all, half per condition of ``--task``, seeds from
``--seed``) with the same checkpoint on one worker each, one after the other:

* ``previous``: torch eager, one trial at a time (``bivla eval --runtime torch --batch 1``, what
  ``bivla eval`` did before the OpenVINO runtime);
* ``current``: the default runtime with ``--batch`` trials side by side.

Each reports trials per minute (wall time from the worker's start to its last trial, model
load included), the median trial wall time and its outcomes; ``ratio`` is current / previous.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from services.policy.runtime.names import RUNTIMES
from services.simulator import gl

ROOT = Path(__file__).resolve().parents[2]


def register(targets: argparse._SubParsersAction) -> None:
    p = targets.add_parser("eval", help="evaluation trials per minute, previous vs current mode")
    p.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    p.add_argument("--checkpoint", type=Path, default=ROOT / "checkpoints" / "bi-vla-default")
    p.add_argument("--task", default="two-target")
    p.add_argument("--trials", type=int, default=20, help="trials per mode (both conditions)")
    p.add_argument("--seed", type=int, default=100, help="first seed")
    p.add_argument("--batch", type=int, default=8, help="trials side by side in current mode")
    p.add_argument("--runtime", choices=RUNTIMES, default="auto",
                   help="runtime of current mode")  # fmt: skip
    p.set_defaults(func=run)


def measure_mode(
    checkpoint: Path, task: str, trials: int, seed: int, runtime: str, batch: int
) -> dict[str, Any]:
    """Run ``trials`` trials on one worker process; their throughput and outcomes."""
    import numpy as np

    from services.evaluation.evaluate import EvalConfig, plan_trials
    from services.evaluation.trials.pool import run_trials
    from services.evaluation.trials.worker import Job

    per_condition = max(1, trials // 2)
    # only plan_trials reads this config: with no videos, nothing is written under ``out``
    config = EvalConfig(checkpoint, task, Path("unused"), trials=per_condition, seed=seed, videos=0)
    specs, _ = plan_trials(config)
    job = Job(str(checkpoint), task, [], runtime=runtime, batch=batch)
    start = time.perf_counter()
    pool = run_trials(job, specs, 1, lambda result, worker: None)
    wall = time.perf_counter() - start
    done = pool.results
    return {
        "runtime": runtime, "batch": batch, "trials": len(done), "wall_s": round(wall, 2),
        "trials_per_minute": round(60.0 * len(done) / wall, 2) if wall > 0 else None,
        "trial_wall_s_median": float(np.median([r.wall_s for r in done])) if done else None,
        "sim_s": round(sum(r.duration_s for r in done), 2),
        "success": sum(r.outcome == "success" for r in done),
        "outcomes": {f"{r.condition}:{r.seed}": r.outcome for r in done},
        "failures": [f.to_json() for f in pool.failures],
    }  # fmt: skip


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    common = (args.checkpoint, args.task, args.trials, args.seed)
    previous = measure_mode(*common, runtime="torch", batch=1)
    current = measure_mode(*common, runtime=args.runtime, batch=args.batch)
    report = {
        "target": "eval", "checkpoint": str(args.checkpoint), "task": args.task,
        "trials_per_mode": args.trials, "seed": args.seed, "workers": 1,
        "previous": previous, "current": current,
        "ratio": round(current["trials_per_minute"] / previous["trials_per_minute"], 3)
        if previous["trials_per_minute"] and current["trials_per_minute"] else None,
    }  # fmt: skip
    print(json.dumps(report, indent=1))
    return 0
