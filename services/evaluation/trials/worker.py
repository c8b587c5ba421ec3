"""An evaluation worker process: ``python -m services.evaluation.trials.worker`` (one simulator and
one policy of its own, one torch thread).

It reads a :class:`Job` as one JSON document on stdin, runs its trials in order and writes one
JSON line per finished trial to stdout (``{"type": "trial", "result": {...}}``), then
``{"type": "done"}``. Progress and logs go to stderr. SIGINT or SIGTERM stops it between ticks
(exit 130); nothing is pickled across the process boundary.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

from bivla.errors import BivlaError
from services.evaluation.trials.results import TrialResult, TrialSpec
from services.evaluation.trials.trial import TrialRunner
from services.simulator import gl

log = logging.getLogger("bivla.eval.worker")


@dataclass
class Job:
    """What a worker runs: ``trials`` of ``task`` with the checkpoint ``policy``.

    Attributes:
        time_limit: sim seconds per trial (``None``: the task's own). device: torch device.
        threads: CPU threads of the runtime. worker: this worker's number (for messages).
        runtime: inference runtime (``auto``, ``openvino``, ``torch``). batch: trials run
            side by side, their chunk queries answered in one forward pass
            (:mod:`services.evaluation.trials.batch`; 1: one trial at a time).
        executor: chunk-executor settings given to the robot (``requery_s``, ``ensemble``,
            ``ensemble_m``, ...: :class:`~services.controller.robot.settings.RobotSettings`
            field names); the rest come from ``BIVLA_ROBOT_*`` or the defaults.
    """

    policy: str
    task: str
    trials: list[TrialSpec] = field(default_factory=list)
    time_limit: float | None = None
    device: str = "cpu"
    threads: int = 1
    worker: int = 0
    executor: dict[str, Any] = field(default_factory=dict)
    runtime: str = "auto"
    batch: int = 1

    def to_json(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "task": self.task,
            "time_limit": self.time_limit,
            "device": self.device,
            "threads": self.threads,
            "worker": self.worker,
            "executor": dict(self.executor),
            "runtime": self.runtime,
            "batch": self.batch,
            "trials": [t.to_json() for t in self.trials],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Job:
        return cls(
            str(data["policy"]),
            str(data["task"]),
            [TrialSpec.from_json(t) for t in data.get("trials", [])],
            data.get("time_limit"),
            str(data.get("device", "cpu")),
            int(data.get("threads", 1)),
            int(data.get("worker", 0)),
            dict(data.get("executor", {})),
            str(data.get("runtime", "auto")),
            int(data.get("batch", 1)),
        )


def describe(result: TrialResult) -> str:
    """One progress line: condition, seed, outcome, phases with their times."""
    phases = " ".join(f"{p} {t:.1f}s" for p, t in result.phases.items()) or "no phase"
    return (
        f"{result.condition} seed {result.seed}: {result.outcome} ({phases}; "
        f"{result.duration_s:.1f} s sim, {result.wall_s:.1f} s wall)"
    )


def run_job(job: Job, emit: Callable[[TrialResult], None]) -> None:
    """Run every trial of ``job`` in this process, calling ``emit`` after each."""
    if job.batch > 1 and len(job.trials) > 1:
        run_batched(job, emit)
        return
    runner = TrialRunner(
        job.policy, job.task, job.time_limit, job.device, job.threads, job.executor, job.runtime
    )
    try:
        for spec in job.trials:
            emit(runner.run(spec))
    finally:
        runner.close()


def run_batched(job: Job, emit: Callable[[TrialResult], None]) -> None:
    """``job``'s trials ``job.batch`` at a time side by side, one policy for all of them."""
    from services.evaluation.trials.batch import run_side_by_side
    from services.policy.inference import Policy

    policy = Policy.load(job.policy, job.device, job.threads, job.runtime)

    def make_runner(slot_policy: Any) -> TrialRunner:
        return TrialRunner(slot_policy, job.task, job.time_limit, executor=job.executor)

    run_side_by_side(policy, job.trials, job.batch, make_runner, emit)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the job on stdin. The arguments (``--worker N --policy DIR``) only label the
    process for ``ps``; the job says everything."""
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    del argv
    logging.basicConfig(
        level=logging.WARNING, stream=sys.stderr, format="%(name)s %(levelname)s %(message)s"
    )
    signal.signal(signal.SIGTERM, _interrupt)
    job = Job.from_json(json.loads(sys.stdin.read()))

    def emit(result: TrialResult) -> None:
        line = {"type": "trial", "result": result.to_json(with_joints=True)}
        print(json.dumps(line), flush=True)
        print(f"[worker {job.worker}] {describe(result)}", file=sys.stderr, flush=True)

    try:
        run_job(job, emit)
    except KeyboardInterrupt:
        return 130
    except BivlaError as exc:
        print(f"[worker {job.worker}] error: {exc}", file=sys.stderr, flush=True)
        return 1
    print(json.dumps({"type": "done"}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
