"""Which stages of ``bivla reproduce`` are done, and which must run, from the stage records.

A stage is **done** when its record (:mod:`services.evaluation.reproduce.records`) was made with the
present key: a collection's settings; a training's settings, its collections' settings and the
recipe (every model and training field the code would train with: a new default retrains); an
evaluation's settings and the weights hash its model's training record holds. So records
chain: new collection settings retrain, new weights re-evaluate, and other settings (workers,
threads) change nothing. A training is keyed on its collections' settings, not their bytes: the
same collection made on another install has other bytes (its parquet and mp4 files record
their writers' versions: docs/experiments/2026-12-18-shift-dropout.md), and keying on bytes
retrained every finished model whenever one stage left needed the data again. The data hash
a training read is in its record (``results["data_sha256"]``).

A stage **must run** when it is not done (and, with ``only`` patterns, is selected), or when
it is done but its output is gone from this machine and a stage that must run reads it: an
evaluation that is done never needs its weights again (a fresh clone holding only the records
has nothing left to run); a training whose weights are missing is redone only for an
evaluation still to run, and a collection only for a training still to run. A configuration
whose encoder weights are not on this machine is **blocked**, with the reason.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

from services.evaluation.reproduce.plan import (
    EVAL_SEED,
    TWO_TARGET,
    DatasetPlan,
    ModelPlan,
    Settings,
)
from services.evaluation.reproduce.records import RecordStore, StageRecord

DATA_SHA256: Final = "data_sha256"
WEIGHTS_SHA256: Final = "weights_sha256"


@dataclass(frozen=True)
class Stage:
    """One stage: ``kind`` collect, train or eval; ``name`` its record's name; ``dataset``
    (collect) or ``model`` (train, eval); ``task`` and ``swap`` of an evaluation."""

    kind: str
    name: str
    dataset: DatasetPlan | None = None
    model: ModelPlan | None = None
    task: str | None = None
    swap: bool = False


def eval_stage_name(model: ModelPlan, task: str, swap: bool) -> str:
    return f"eval/{model.name}/{task}{'-swap' if swap else ''}"


def evaluations(model: ModelPlan, settings: Settings) -> list[tuple[str, bool]]:
    """(task, instruction swap) pairs ``model`` is evaluated on."""
    pairs = [(task, False) for task in model.tasks]
    # a curve point measures success against data, not language following: no swap
    bi_vla_two_target = model.variant == "bi-vla" and TWO_TARGET in model.tasks
    if settings.swap and bi_vla_two_target and model.curve is None:
        pairs.append((TWO_TARGET, True))
    return pairs


def plan_stages(
    datasets: Sequence[DatasetPlan], models: Sequence[ModelPlan], settings: Settings
) -> list[Stage]:
    """Every stage in run order: the collections, then each model's training and its
    evaluations (so a sitting that trains a model also evaluates it)."""
    stages = [Stage("collect", f"collect/{d.name}", dataset=d) for d in datasets]
    for model in models:
        stages.append(Stage("train", f"train/{model.name}", model=model))
        stages += [
            Stage("eval", eval_stage_name(model, task, swap), model=model, task=task, swap=swap)
            for task, swap in evaluations(model, settings)
        ]
    return stages


def collect_key(plan: DatasetPlan) -> dict[str, Any]:
    return {"tasks": list(plan.tasks), "per_condition": plan.per_condition, "seed": plan.seed}


class Progress:
    """The state of every stage of one plan, read from ``records`` (see the module docstring).

    ``present(stage, sha256)``: this machine holds the output of a done ``stage`` whose record
    says ``sha256`` (a collect's dataset, a train's weights). ``recipe(model)``: the model and
    training fields ``model`` is trained with (part of its training's key: see
    :func:`services.evaluation.reproduce.training.recipe`). ``blocked``: model name -> why it
    cannot train here. ``only``: glob patterns of stage names to run (empty: all). ``fresh``:
    trust no record.
    """

    def __init__(
        self, records: RecordStore, settings: Settings, datasets: Sequence[DatasetPlan],
        models: Sequence[ModelPlan], present: Callable[[Stage, Any], bool],
        recipe: Callable[[ModelPlan], dict[str, Any]], blocked: dict[str, str] | None = None,
        only: Sequence[str] = (), fresh: bool = False,
    ) -> None:  # fmt: skip
        self.records, self.settings, self.present = records, settings, present
        self.recipe: Callable[[ModelPlan], dict[str, Any]] = recipe
        self._recipes: dict[str, dict[str, Any]] = {}
        self.blocked, self.only, self.fresh = blocked or {}, tuple(only), fresh
        self.stages = plan_stages(datasets, models, settings)
        self.by_name = {s.name: s for s in self.stages}
        self.datasets = {d.name: d for d in datasets}

    # -- keys and records ---------------------------------------------------------------
    def key(self, stage: Stage) -> dict[str, Any] | None:
        """What ``stage``'s record must hold; ``None`` while an input stage is not done."""
        if stage.dataset is not None:
            return collect_key(stage.dataset)
        if stage.model is None:
            raise ValueError(f"{stage.name}: a train or eval stage needs its model")
        if stage.kind == "train":
            return self._train_key(stage.model)
        trained = self.record(self.by_name[f"train/{stage.model.name}"])
        if trained is None:
            return None
        s = self.settings
        return {"weights_sha256": trained.outputs.get(WEIGHTS_SHA256), "trials": s.trials,
                "seed": EVAL_SEED, "swap": stage.swap, "time_limit": s.time_limit,
                "videos": s.videos}  # fmt: skip

    def _train_key(self, model: ModelPlan) -> dict[str, Any] | None:
        data = {}
        for name in model.datasets:
            record = self.record(self.by_name[f"collect/{name}"])
            if record is None:
                return None
            data[name] = {"collected": collect_key(self.datasets[name])}
        s = self.settings
        return {"variant": model.variant, "encoder": model.encoder, "datasets": data,
                "steps": s.steps, "batch_size": s.batch_size, "seed": model.seed,
                "model": s.to_json()["model"], "recipe": self.recipe_of(model)}  # fmt: skip

    def recipe_of(self, model: ModelPlan) -> dict[str, Any]:
        """``model``'s recipe (``{"policy": ..., "training": ...}``), computed once."""
        if model.name not in self._recipes:  # imports torch the first time: once per model
            self._recipes[model.name] = self.recipe(model)
        return self._recipes[model.name]

    def record(self, stage: Stage) -> StageRecord | None:
        """``stage``'s record if it matches its present key (the stage is done)."""
        if self.fresh:
            return None
        key = self.key(stage)
        return None if key is None else self.records.matching(stage.name, key)

    # -- what must run ------------------------------------------------------------------
    def selected(self, stage: Stage) -> bool:
        return not self.only or any(fnmatch.fnmatchcase(stage.name, p) for p in self.only)

    def blocked_reason(self, stage: Stage) -> str | None:
        return None if stage.model is None else self.blocked.get(stage.model.name)

    def needed(self, stage: Stage) -> bool:
        """``stage`` must run now (see the module docstring)."""
        if self.blocked_reason(stage) is not None:
            return False
        record = self.record(stage)
        if stage.kind == "eval":
            return record is None and self.selected(stage)
        readers = [s for s in self.readers(stage) if self.needed(s)]
        if record is None:
            return self.selected(stage) or bool(readers)
        return bool(readers) and not self.present(stage, self.output_hash(record))

    def readers(self, stage: Stage) -> list[Stage]:
        """The stages that read ``stage``'s output."""
        if stage.dataset is not None:
            name = stage.dataset.name
            return [
                s for s in self.stages if s.model and s.kind == "train" and name in s.model.datasets
            ]
        if stage.kind == "train":
            return [s for s in self.stages if s.kind == "eval" and s.model == stage.model]
        return []

    @staticmethod
    def output_hash(record: StageRecord) -> Any:
        return record.outputs.get(DATA_SHA256 if record.kind == "collect" else WEIGHTS_SHA256)

    def state(self, stage: Stage) -> str:
        """``done``, ``rebuild`` (done, but its missing output is needed again), ``left``,
        ``unselected`` (left, but not in ``only``) or ``blocked``."""
        if self.blocked_reason(stage) is not None:
            return "blocked"
        done, needed = self.record(stage) is not None, self.needed(stage)
        if done:
            return "rebuild" if needed else "done"
        return "left" if needed else "unselected"
