"""The records side of one ``bivla reproduce`` run: which stages it runs, whether this
machine still holds a done stage's output, and the record a finished stage writes.

Layout of the output folder ``OUT`` (not committed): ``datasets/<name>``,
``checkpoints/<model>``, ``eval/<model>/<task>[-swap]``.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bivla.code_version import code_commit
from services.evaluation.reproduce.plan import DatasetPlan, ModelPlan, Settings
from services.evaluation.reproduce.progress import DATA_SHA256, WEIGHTS_SHA256, Progress, Stage
from services.evaluation.reproduce.provenance import (
    dataset_hash,
    machine,
    portable_report,
    train_log,
    weights_hash,
)
from services.evaluation.reproduce.records import (
    RecordError,
    RecordStore,
    StageRecord,
    normalise,
)
from services.evaluation.reproduce.status import minutes
from services.evaluation.reproduce.training import recipe
from services.policy.training.code_history import recorded_history


def checkpoint_folder(out: Path, model: ModelPlan) -> Path:
    return out / "checkpoints" / model.name


class Ledger:
    """The stage records of a run in ``out`` (``records``), its :class:`Progress` and the
    presence of outputs here. ``say``: one line of progress for the user. ``run_command``: the
    ``bivla reproduce`` command line, kept in every record."""

    def __init__(
        self, records: RecordStore, out: Path, settings: Settings,
        datasets: Sequence[DatasetPlan], models: Sequence[ModelPlan],
        blocked: dict[str, str], only: Sequence[str], say: Callable[[str], None],
        run_command: str = "bivla reproduce",
    ) -> None:  # fmt: skip
        self.records, self.out, self.settings, self.say = records, out, settings, say
        self.run_command = run_command
        self.progress = Progress(records, settings, datasets, models, self.present,
                                 lambda model: recipe(model, settings), blocked, only)  # fmt: skip
        self._hashes: dict[Path, str | None] = {}
        self._provenance: dict[str, Any] = {}

    def stage(self, name: str) -> Stage:
        return self.progress.by_name[name]

    def folder(self, stage: Stage) -> Path:
        """Where ``stage``'s output lies in ``out``."""
        if stage.dataset is not None:
            return self.out / "datasets" / stage.dataset.name
        if stage.kind == "train" and stage.model is not None:
            return checkpoint_folder(self.out, stage.model)
        return self.out / stage.name

    def present(self, stage: Stage, sha256: Any) -> bool:
        """``out`` holds the output of ``stage`` that its record hashes as ``sha256`` (a
        dataset's content hash, a checkpoint's weights)."""
        folder = self.folder(stage)
        marker = folder if stage.kind == "collect" else folder / "config.json"
        if not marker.exists():
            return False
        if folder not in self._hashes:
            hasher = dataset_hash if stage.kind == "collect" else weights_hash
            self._hashes[folder] = hasher(folder)
        return self._hashes[folder] == sha256

    def skip(self, name: str) -> bool:
        """Whether stage ``name`` does not run now; says why (reused), or that a done stage's
        missing output is made again."""
        stage, progress = self.stage(name), self.progress
        done = progress.record(stage)
        if progress.needed(stage):
            if done is not None:
                what = "dataset" if stage.dataset else f"weights of {stage.model.name}"  # type: ignore[union-attr]
                redo = "collecting again" if stage.dataset else "retraining"
                self.say(f"{name}: {what} missing (record at {self.records.path(name)}); "
                         f"{redo}: ~{minutes(done.wall_s)}")  # fmt: skip
            return False
        if done is not None:
            self.say(f"{name}: reused (record at {self.records.path(name)})")
        return True

    def put(
        self, name: str, wall_s: float, command: str, outputs: dict[str, Any],
        results: dict[str, Any],
    ) -> Path:  # fmt: skip
        """Write the record of stage ``name``, which just finished; returns its file.

        Raises:
            RecordError: an input stage has no record, or the record is over the bound.
        """
        stage = self.stage(name)
        self._hashes.pop(self.folder(stage), None)
        key = self.progress.key(stage)
        if key is None:
            raise RecordError(f"{name}: an input stage has no record")
        self.pin_provenance()
        # as JSON reads it back (the recipe's tuples as lists), so the cached record matches
        record = StageRecord(name, normalise(key), outputs, results, command, self.run_command,
                             wall_s=round(wall_s, 1),
                             finished_at=_now(), **self._provenance)  # fmt: skip
        return self.records.put(record)

    def pin_provenance(self) -> None:
        """Take the code commit and the machine now, for every record this run writes: the
        code that ran is the checkout as the run began, not as a stage ended (a commit made
        meanwhile does not change what a running process has loaded). Called as a run starts;
        later calls keep the first."""
        if not self._provenance:
            self._provenance = {"code_commit": code_commit(),
                                "machine": machine(self.settings.threads)}  # fmt: skip

    def put_collection(self, name: str, wall_s: float, command: str, summary: dict) -> None:
        folder = self.folder(self.stage(name))
        self.put(name, wall_s, command, {DATA_SHA256: dataset_hash(folder)}, summary)

    def put_training(self, name: str, wall_s: float, info: dict[str, Any]) -> None:
        folder = self.folder(self.stage(name))
        results = {k: info.get(k) for k in ("step", "loss", "samples", "episodes", "tasks")}
        results["train_log"] = train_log(folder)
        # the commits the checkpoint says trained it: for an adopted or resumed run, not only
        # the commit this process (the record's code_commit) began with
        results["trained_by"] = recorded_history(folder)
        results[DATA_SHA256] = self._data_read(self.stage(name))
        outputs = {WEIGHTS_SHA256: weights_hash(folder)}
        self.put(name, wall_s, str(info.get("command", "")), outputs, results)

    def _data_read(self, stage: Stage) -> dict[str, Any]:
        """The data hash of each dataset a training read, from its collection's record (the
        data in ``out`` match it, or they would have been collected again)."""
        hashes = {}
        for dataset in stage.model.datasets:  # type: ignore[union-attr]
            record = self.progress.record(self.stage(f"collect/{dataset}"))
            hashes[dataset] = None if record is None else record.outputs.get(DATA_SHA256)
        return hashes

    def put_evaluation(self, name: str, command: str, report: dict[str, Any]) -> None:
        """The record of an evaluation: its report, or, when that is over the records' bound,
        the report without its per-trial rows (``trials_left_out`` says how many)."""
        report = portable_report(report, self.out)
        wall = float(report["wall_time_s"])
        try:
            self.put(name, wall, command, {}, {"report": report})
        except RecordError:
            short = {**report, "trials": [], "trials_left_out": len(report["trials"])}
            self.put(name, wall, command, {}, {"report": short})


def _now() -> str:
    return datetime.datetime.now().isoformat(timespec="seconds")
