"""``bivla reproduce --status``: what is done, what is left, and how long the rest takes.

Estimates, per stage left: a stage done before whose output is missing takes what its record
measured; others take the mean of the records' measured wall times of similar stages
(collections per demonstration; trainings with the same steps, batch and model; evaluations
with the same trials and time limit), else the constants below, measured on the project's
2-core VM (docs/experiments/2026-12-15-evaluation-timings.md).
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Final

from services.evaluation.reproduce.plan import Settings
from services.evaluation.reproduce.progress import Progress, Stage
from services.evaluation.reproduce.records import StageRecord

COLLECT_S_PER_DEMO: Final = 6.0
"""Wall s per demonstration (70 s for 12 on 2026-12-15), services' start-up included."""
TRAIN_SAMPLES_PER_S: Final = {1: 20.5, 2: 22.0}
"""Training samples per wall s of ``bivla train``'s default (frozen 15, bf16, fused AdamW,
image shifts and state dropout, so without the frozen trunk's feature cache) by torch threads:
at 1, two 8000-step runs side by side on one task's 3 Up + 3 Down took 52 min each
(2026-12-25, docs/experiments/2026-12-18-shift-dropout.md); at 2, that scaled by the bench's
two-to-one-thread ratio (22.5 / 21.0)."""
TINY_TRAIN_S_PER_STEP: Final = 0.6
"""Wall s per step of ``--quick``'s tiny model (5 models x 20 steps in 30 s, with loading)."""
EVAL_CORE_S_PER_SIM_S: Final = 0.18
"""CPU-core s of a batched evaluation trial per sim s of its time limit: 3.4-4.1 s per
20 s trial at one worker per core (2026-12-18, eight evaluations of 100 trials of the
default recipe's models, results/2026-12-18-steps8000 and -decoder1; trials that succeed end
early). Divided among ``min(workers, VM_CORES)`` workers."""
VM_CORES: Final = 2
"""The project's VM (a constant, so the results page is the same on every machine)."""
TASK_TIME_LIMIT_S: Final = 20.0


@dataclass(frozen=True)
class StageStatus:
    """One stage's line: ``state`` (see :meth:`Progress.state`), measured ``wall_s`` of a done
    stage, ``estimate_s`` of one to run and its ``basis``, ``reason`` of a blocked one."""

    stage: str
    state: str
    wall_s: float | None = None
    estimate_s: float | None = None
    basis: str = ""
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v not in (None, "")}


def minutes(seconds: float) -> str:
    """``45 s``, ``12 min``, ``2.3 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _demos(key: dict[str, Any]) -> int:
    return 2 * int(key.get("per_condition", 1)) * len(key.get("tasks", ()))


def _similar(record: StageRecord, stage: Stage, s: Settings, training: Any) -> bool:
    """Whether ``record`` times a stage like ``stage``; ``training``: the training recipe of
    ``stage``'s model (a train stage), whose augmentations change its speed."""
    if record.kind != stage.kind or record.stage == stage.name:
        return False
    if stage.kind == "train":
        wanted = {"steps": s.steps, "batch_size": s.batch_size, "model": s.to_json()["model"]}
        recipe = (record.key.get("recipe") or {}).get("training")
        return recipe == training and all(record.key.get(k) == v for k, v in wanted.items())
    if stage.kind == "eval":
        return record.key.get("trials") == s.trials and record.key.get("time_limit") == s.time_limit
    return True


def _constant(stage: Stage, key: dict[str, Any], s: Settings) -> tuple[float, str]:
    if stage.kind == "collect":
        return COLLECT_S_PER_DEMO * _demos(key), f"{COLLECT_S_PER_DEMO:g} s per demonstration"
    if stage.kind == "train":
        if s.model:
            return TINY_TRAIN_S_PER_STEP * s.steps, f"{TINY_TRAIN_S_PER_STEP:g} s per tiny step"
        rate = TRAIN_SAMPLES_PER_S[min(max(s.threads, 1), 2)]
        return s.steps * s.batch_size / rate, f"{rate:g} samples/s"
    cores = max(1, min(s.workers, VM_CORES))
    per_trial = EVAL_CORE_S_PER_SIM_S * (s.time_limit or TASK_TIME_LIMIT_S) / cores
    conditions = 2
    return s.trials * conditions * per_trial, f"{per_trial:.2g} s per trial"


def estimate_s(
    stage: Stage, progress: Progress, records: Iterable[StageRecord]
) -> tuple[float, str]:
    """Wall s ``stage`` is expected to take here, and what the figure is based on."""
    own = progress.record(stage)
    if own is not None:
        return own.wall_s, "its record"
    key = progress.key(stage) or {}
    if stage.dataset is not None:
        key = {"per_condition": stage.dataset.per_condition, "tasks": stage.dataset.tasks}
    training = None
    if stage.kind == "train" and stage.model is not None:
        training = progress.recipe_of(stage.model)["training"]
    similar = [r for r in records if _similar(r, stage, progress.settings, training)]
    if stage.kind == "collect" and similar:
        per_demo = statistics.mean(r.wall_s / max(1, _demos(r.key)) for r in similar)
        return per_demo * _demos(key), f"{len(similar)} similar record(s)"
    if similar:
        return statistics.mean(r.wall_s for r in similar), f"{len(similar)} similar record(s)"
    return _constant(stage, key, progress.settings)


def stage_statuses(progress: Progress) -> list[StageStatus]:
    """Every stage of the plan, in run order."""
    records = list(progress.records.all().values())
    lines = []
    for stage in progress.stages:
        state = progress.state(stage)
        if state == "blocked":
            encoder = stage.model.encoder if stage.model else None
            reason = f"no {encoder} weights here (services/language/README.md, Weights)"
            lines.append(StageStatus(stage.name, state, reason=reason))
        elif state == "done":
            lines.append(StageStatus(stage.name, state, wall_s=progress.record(stage).wall_s))  # type: ignore[union-attr]
        else:
            estimate, basis = estimate_s(stage, progress, records)
            lines.append(StageStatus(stage.name, state, estimate_s=round(estimate, 1), basis=basis))
    return lines


def status_json(lines: list[StageStatus], records: str, jobs: int = 1) -> dict[str, Any]:
    """``--status --json``: the stages, the counts and the time left (s): ``estimate_left_s``
    the stages' own times added up, ``estimate_wall_s`` with ``jobs`` trainings at once (their
    time divided by ``jobs``; the collections and evaluations as they are)."""
    count = {s: sum(line.state == s for line in lines) for s in ("done", "left", "rebuild")}
    todo = [line for line in lines if line.state in ("left", "rebuild")]
    left = sum(line.estimate_s or 0.0 for line in todo)
    training = sum(line.estimate_s or 0.0 for line in todo if line.stage.startswith("train/"))
    return {"records": records, "stages": [line.to_json() for line in lines],
            "done": count["done"], "left": count["left"] + count["rebuild"],
            "blocked": sum(line.state == "blocked" for line in lines),
            "estimate_left_s": round(left, 1), "jobs": jobs,
            "estimate_wall_s": round(left - training + training / jobs, 1)}  # fmt: skip


def status_text(lines: list[StageStatus], records: str, jobs: int = 1) -> str:
    """``--status``: one line per stage, then the totals."""
    data = status_json(lines, records, jobs)
    width = max(len(line.stage) for line in lines)
    rows = []
    for line in lines:
        if line.state == "done":
            detail = f"took {minutes(line.wall_s or 0.0)}"
        elif line.state == "blocked":
            detail = line.reason
        else:
            detail = f"~{minutes(line.estimate_s or 0.0)} ({line.basis})"
            if line.state == "rebuild":
                detail += "; done, but its output is missing here and a stage left needs it"
        rows.append(f"{line.state:<10} {line.stage:<{width}}  {detail}")
    left = f"~{minutes(data['estimate_left_s'])} left"
    if jobs > 1:
        left += f" (~{minutes(data['estimate_wall_s'])} with --jobs {jobs})"
    rows.append(f"records: {records}: {data['done']} done, {data['left']} left, "
                f"{data['blocked']} blocked; estimated {left}")  # fmt: skip
    return "\n".join(rows)
