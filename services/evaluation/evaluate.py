"""``evaluate(config)``: N trials per condition of one task with one policy -> report and media.

Trial ``i`` of every condition uses seed ``seed + i``; the conditions and their instructions come
from the task. With ``instruction_swap`` each condition is run with the *other* condition's
instruction (does the policy follow language?). Writes, under ``config.out``: ``eval.json``
(schema ``bivla-eval/1``), ``table.md`` (the paper's format), ``videos/*.mp4`` (the first
``videos`` trials of each condition) and ``joints.png`` (every trial's joint angles).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.evaluation.errors import EvaluationError
from services.evaluation.report import ReportInputs, build_report, report_markdown
from services.evaluation.trials.pool import PoolResult, run_trials
from services.evaluation.trials.results import TrialResult, TrialSpec
from services.evaluation.trials.trial import executor_report, robot_settings
from services.evaluation.trials.worker import Job, describe

MAX_BATCH = 64
"""Most trials one worker runs side by side (each has a simulator and renderer)."""


@dataclass
class EvalConfig:
    """One evaluation.

    Attributes:
        policy: checkpoint folder. task: ``two-target``, ``two-source`` or ``three-ball``.
        out: folder for the report and media. trials: per condition. seed: first seed.
        workers: worker processes (0: this process). instruction_swap: see the module doc.
        time_limit: sim seconds per trial (``None``: the task's, 20 s). videos: trials per
            condition to film. device: torch device. json_path: the report's path (default
            ``out/eval.json``). method: the table's method label (default: the model id).
        executor: the robot's chunk-executor settings to use (``requery_s``, ``ensemble``,
            ``ensemble_m``; unset ones: ``BIVLA_ROBOT_*`` or the defaults). runtime: the
            inference runtime (``auto``, ``openvino``, ``torch``). batch: trials each worker
            runs side by side, answered in one forward pass (1: one at a time). The values in
            force are reported under ``settings.executor``.
    """

    policy: Path
    task: str
    out: Path
    trials: int = 10
    seed: int = 0
    workers: int = 1
    instruction_swap: bool = False
    time_limit: float | None = None
    videos: int = 1
    device: str = "cpu"
    json_path: Path | None = None
    method: str | None = None
    executor: dict[str, Any] = field(default_factory=dict)
    runtime: str = "auto"
    batch: int = 8


def plan_trials(config: EvalConfig) -> tuple[list[TrialSpec], dict[str, str]]:
    """The trials in order (condition by condition, seed ``seed + i``) and each condition's
    instruction.

    Raises:
        services.simulator.errors.UnknownTaskError: no such task. EvaluationError: trials or
            batch < 1.
    """
    from services.simulator.tasks import make_task

    if config.trials < 1:
        raise EvaluationError(f"--trials must be >= 1, got {config.trials}")
    if not 1 <= config.batch <= MAX_BATCH:
        raise EvaluationError(f"--batch must be 1..{MAX_BATCH}, got {config.batch}")
    task = make_task(config.task)
    conditions = list(task.conditions)
    instructions = {c: task.instruction(c) for c in conditions}
    specs = []
    for number, condition in enumerate(conditions):
        given = conditions[(number + 1) % len(conditions)] if config.instruction_swap else condition
        for i in range(config.trials):
            video = None
            if i < config.videos:
                video = str(config.out / "videos" / f"{condition}-seed{config.seed + i}.mp4")
            specs.append(TrialSpec(condition, config.seed + i, instructions[given], video))
    return specs, instructions


def policy_info(path: Path) -> dict[str, Any]:
    """``{"path", "model_id", "variant", "encoder"}`` of a checkpoint folder (without loading
    the weights).

    Raises:
        EvaluationError: no ``config.json`` in ``path``.
    """
    config = path / "config.json"
    if not config.is_file():
        raise EvaluationError(f"{path} is not a policy checkpoint (no config.json)")
    model = json.loads(config.read_text()).get("model", {})
    return {
        "path": str(path),
        "model_id": path.name,
        "variant": model.get("variant"),
        "encoder": model.get("encoder"),
    }


def _plot(config: EvalConfig, results: list[TrialResult]) -> list[str]:
    import numpy as np

    from services.evaluation.media import write_joint_plot

    curves = [
        (
            r.condition,
            np.asarray(r.joints.t),
            np.asarray(r.joints.follower),
            np.asarray(r.joints.leader),
        )
        for r in results
        if r.joints is not None and len(r.joints.t) >= 2
    ]
    if not curves:
        return []
    swap = ", instruction swap" if config.instruction_swap else ""
    title = (
        f"{config.policy.name} on {config.task}{swap}: joint angles of {len(curves)} "
        "trials (red Up, blue Down)"
    )
    return [str(write_joint_plot(config.out / "joints.png", curves, title))]


def evaluate(config: EvalConfig, say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the evaluation, write its files, return the report (see the module docstring).

    ``say`` gets one progress line per trial (default: stderr).

    Raises:
        EvaluationError: bad settings or checkpoint. KeyboardInterrupt is not raised: the
            trials done so far are reported with ``complete = false``.
    """
    say = say or (lambda line: print(line, file=sys.stderr, flush=True))
    info = policy_info(config.policy)
    specs, instructions = plan_trials(config)
    settings = _settings(config)  # checks the executor settings before any worker starts
    config.out.mkdir(parents=True, exist_ok=True)
    job = Job(str(config.policy), config.task, [], config.time_limit, config.device,
              executor=dict(config.executor), runtime=config.runtime,
              batch=config.batch)  # fmt: skip
    begin, done = time.perf_counter(), [0]

    def on_result(result: TrialResult, worker: int) -> None:
        done[0] += 1
        say(f"[{done[0]}/{len(specs)}] {config.task} w{worker} {describe(result)}")

    pool = run_trials(job, specs, config.workers, on_result)
    _say_problems(pool, len(specs), say)
    settings["runtime_used"] = sorted({r.runtime for r in pool.results if r.runtime})
    report = build_report(ReportInputs(
        policy=info, task=config.task, conditions=list(instructions), instructions=instructions,
        instruction_swap=config.instruction_swap, settings=settings,
        results=pool.results, planned=len(specs), wall_time_s=time.perf_counter() - begin,
        failures=[f.to_json() for f in pool.failures],
        videos=sorted(r.video for r in pool.results if r.video),
        plots=_plot(config, pool.results),
    ))  # fmt: skip
    _write(config, report)
    return report


def _say_problems(pool: PoolResult, planned: int, say: Callable[[str], None]) -> None:
    for failure in pool.failures:
        say(f"worker {failure.worker} failed (exit {failure.returncode}, {failure.unfinished} "
            f"trials not run); its stderr ended with:\n{failure.stderr_tail}")  # fmt: skip
    if pool.interrupted:
        say(f"interrupted: {len(pool.results)} of {planned} trials finished")


def _settings(config: EvalConfig) -> dict[str, Any]:
    from services.simulator.tasks import make_task

    task = make_task(config.task)
    robot = robot_settings(config.task, task.conditions[0], config.executor)
    limit = config.time_limit or task.time_limit
    return {
        "trials_per_condition": config.trials,
        "seed": config.seed,
        "workers": config.workers,
        "time_limit_s": float(limit),
        "clock": "lockstep",
        "device": config.device,
        "runtime": config.runtime,
        "batch": config.batch,
        "videos_per_condition": config.videos,
        "executor": executor_report(robot),
    }


def _write(config: EvalConfig, report: dict[str, Any]) -> None:
    path = config.json_path or config.out / "eval.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(report, indent=1) + "\n")
    temporary.replace(path)
    (config.out / "table.md").write_text(report_markdown(report, config.method))
