"""``bivla reproduce``: the paper's experiment end to end, as resumable stages.

1. **collect**: scripted-operator demonstrations through a robot service (``bivla collect``'s
   machinery; a private router and a ``lockstep`` robot are started for it, logs in
   ``OUT/logs/services.log``) into ``OUT/datasets/<name>``.
2. **train**: every configuration of :mod:`.plan` on DABI samples of its
   datasets into ``OUT/checkpoints/<name>`` (the training API of ``bivla train``; resumes an
   interrupted run from its last checkpoint). Configurations whose encoder weights are missing
   are recorded as skipped, with the reason.
3. **eval**: every (model, task) pair with ``bivla eval``'s machinery into
   ``OUT/eval/<model>/<task>[-swap]`` (report, table, videos, joint plots).
4. **results**: ``docs/results.md`` (or ``--results``), from the stage records alone
   (:mod:`services.evaluation.reproduce.page.results`).

Every finished stage writes its record (:mod:`services.evaluation.reproduce.records`, default
``results/reproduce/``); a rerun skips every stage whose record matches its inputs, here or on
another machine (:mod:`.progress`). ``OUT/manifest.json`` keeps what only this machine needs:
a training running (it resumes), stages failed or skipped.
"""

from __future__ import annotations

import contextlib
import shutil
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bivla.errors import BivlaError
from services.evaluation.reproduce.adoption import AdoptionError, adopt, trained_wall_s
from services.evaluation.reproduce.ledger import Ledger, checkpoint_folder
from services.evaluation.reproduce.manifest import Manifest
from services.evaluation.reproduce.page.results import write_page
from services.evaluation.reproduce.plan import EVAL_SEED, DatasetPlan, ModelPlan, Settings
from services.evaluation.reproduce.plan import datasets as dataset_plans
from services.evaluation.reproduce.plan import models as model_plans
from services.evaluation.reproduce.progress import collect_key, eval_stage_name, evaluations
from services.evaluation.reproduce.records import RecordStore
from services.evaluation.reproduce.training_jobs import InProcessJob, ProcessJob, TrainingJobError

TrainingJob = InProcessJob | ProcessJob

ROBOT = "omx0"
COLLECT_TIMEOUT_S = 300.0
"""Wall seconds to wait for one demonstration's outcome."""
SERVICES_TIMEOUT_S = 180.0
POLL_S = 2.0
"""How often the trainings running in processes are checked, s."""


class ReproduceError(BivlaError):
    """A stage failed (its record in the manifest says why)."""


@dataclass
class Options:
    """out: output folder (datasets, weights, media: not committed). results: the results
    page. fresh: ignore the old manifest and records. command: the command line that started
    this. records: the stage records (default ``OUT/records``). only: glob patterns of the
    stages to run, with what they need (empty: every stage)."""

    out: Path
    results: Path
    settings: Settings
    fresh: bool = False
    command: str = "bivla reproduce"
    records: Path | None = None
    only: tuple[str, ...] = ()


def weights_missing(encoder: str | None) -> str | None:
    """Why ``encoder``'s weights cannot be used here (``None``: they are found, or no encoder
    is needed), looked up as the language service does, without loading them."""
    if encoder is None:
        return None
    from services.language.encoders import find_weights
    from services.language.errors import MissingWeightsError

    try:
        find_weights(encoder)
    except MissingWeightsError as exc:
        return str(exc)
    return None


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def collection_services(log: Path) -> Iterator[Any]:
    """A private router and a ``lockstep`` robot service for ``bivla collect``'s machinery;
    yields the bus settings that reach them. Their logs go to ``log``."""
    from bivla.bus import BusSettings
    from bivla.deploy.launcher import running
    from bivla.deploy.local import LocalSystem, local_launcher

    log.parent.mkdir(parents=True, exist_ok=True)
    system = LocalSystem(
        checkpoint="-", data=str(log.parent), clock="lockstep", port=_free_port(), gateway_port=0
    )
    with log.open("a") as stream:
        launcher, endpoint = local_launcher(system, out=stream, only={"router", "robot"})
        with running(launcher, endpoint, SERVICES_TIMEOUT_S):
            yield BusSettings(mode="client", connect=[endpoint], connect_timeout_ms=10_000)


class Reproduction:
    """Runs the stages of one output folder (see the module docstring)."""

    def __init__(self, options: Options, say: Callable[[str], None]) -> None:
        self.options, self.settings, self.say = options, options.settings, say
        self.out = options.out
        self.manifest = Manifest(self.out / "manifest.json", fresh=options.fresh)
        self.manifest.data["settings"] = self.settings.to_json()
        self.manifest.data["command"] = options.command
        self.siglip_missing = weights_missing("siglip")
        self.datasets = dataset_plans(self.settings)
        self.models = model_plans(self.settings, siglip=self.siglip_missing is None)
        self.records = RecordStore(options.records or self.out / "records", options.fresh)
        blocked = {m.name: why for m in self.models if (why := weights_missing(m.encoder))}
        self.ledger = Ledger(self.records, self.out, self.settings, self.datasets, self.models,
                             blocked, options.only, say, options.command)  # fmt: skip
        self._began: dict[str, float] = {}
        self._resumed: set[str] = set()

    def run(self) -> Path:
        """Every stage, then the results page; returns its path.

        Raises:
            ReproduceError: a stage failed (the manifest records which and why).
        """
        begin = time.perf_counter()
        self.ledger.pin_provenance()
        self.collect_all()
        self.train_and_evaluate()
        self.manifest.data["last_run_wall_s"] = round(time.perf_counter() - begin, 1)
        self.manifest.save()
        path = write_page(self.options.results, self.records, self.settings)
        self.say(f"results: {path}")
        return path

    def evaluations(self, model: ModelPlan) -> list[tuple[str, bool]]:
        """(task, instruction swap) pairs ``model`` is evaluated on."""
        return evaluations(model, self.settings)

    # -- collect ------------------------------------------------------------------------
    def collect_all(self) -> None:
        pending = [p for p in self.datasets if not self.ledger.skip(f"collect/{p.name}")]
        if not pending:
            return
        self.say("starting a router and a lockstep robot for the demonstrations ...")
        with collection_services(self.out / "logs" / "services.log") as bus:
            for plan in pending:
                self.collect(plan, bus)

    def collect(self, plan: DatasetPlan, bus: Any) -> None:
        from services.recorder.collection.collector import run_collection
        from services.recorder.errors import RecorderError

        name, params = f"collect/{plan.name}", collect_key(plan)
        folder = self.out / "datasets" / plan.name
        shutil.rmtree(folder, ignore_errors=True)  # a collection does not resume
        command = (
            f"bivla collect --task {','.join(plan.tasks)} --per-condition "
            f"{plan.per_condition} --seed {plan.seed} --out {folder}"
        )
        self.say(f"{name}: {command}")
        begin = time.perf_counter()
        try:
            report = run_collection(bus, ROBOT, list(plan.tasks), plan.per_condition, folder,
                                    plan.seed, COLLECT_TIMEOUT_S, progress=False)  # fmt: skip
        except RecorderError as exc:
            self.manifest.record(name, "failed", params, reason=str(exc), command=command)
            raise ReproduceError(f"{name} failed: {exc}") from exc
        wall = round(time.perf_counter() - begin, 1)
        self.manifest.record(name, "done", params, wall_s=wall,
                             dataset=str(folder.relative_to(self.out)), kept=len(report.kept),
                             summary=report.summary(), command=command)  # fmt: skip
        summary = {"kept": len(report.kept), "summary": report.summary()}
        self.ledger.put_collection(name, wall, command, summary)
        self.say(f"{name}: {report.summary()}")

    # -- train --------------------------------------------------------------------------
    def checkpoint(self, model: ModelPlan) -> Path:
        return checkpoint_folder(self.out, model)

    def train_params(self, model: ModelPlan) -> dict[str, Any]:
        """The training's key: its settings and its collections' settings (progress.py)."""
        return self.ledger.progress.key(self.ledger.stage(f"train/{model.name}")) or {}

    def train_and_evaluate(self) -> None:
        """Every model's training, each followed by its evaluations (a model's rows in one
        sitting). Up to ``settings.jobs`` trainings run at once, each in its own process
        (:mod:`.training_jobs`; one: in this process, in order); the evaluations run here, one
        at a time, while the other trainings go on. A failure stops the trainings running
        (they resume from their last save on the next run) and is raised."""
        waiting, running = list(self.models), dict[ModelPlan, TrainingJob]()
        ready: list[tuple[ModelPlan, str, bool]] = []
        try:
            while waiting or running or ready:
                for model in [m for m, job in running.items() if job.done()]:
                    self.finish_training(model, running.pop(model))
                    ready += [(model, task, swap) for task, swap in self.evaluations(model)]
                while waiting and len(running) < self.settings.jobs:
                    model = waiting.pop(0)
                    job = self.start_training(model)
                    if job is None:  # nothing to train: its evaluations may still be left
                        ready += [(model, task, swap) for task, swap in self.evaluations(model)]
                    else:
                        running[model] = job
                if ready:
                    self.evaluate(*ready.pop(0))
                elif running and not any(job.done() for job in running.values()):
                    time.sleep(POLL_S)
        finally:
            for job in running.values():
                job.stop()

    def start_training(self, model: ModelPlan) -> TrainingJob | None:
        """Start ``model``'s training (``None``: done already, or blocked)."""
        name, params = f"train/{model.name}", self.train_params(model)
        missing = self.ledger.progress.blocked_reason(self.ledger.stage(name))
        if missing is not None:
            self.manifest.record(name, "skipped", params, reason=missing)
            self.say(f"{name}: skipped: no {model.encoder} weights ({missing.splitlines()[0]})")
            return None
        folder = self.checkpoint(model)
        if self.ledger.skip(name):
            return None
        resume = self.manifest.resumable(name, params) and (folder / "config.json").exists()
        if not resume:
            shutil.rmtree(folder, ignore_errors=True)
        self.manifest.record(name, "running", params)
        self.say(
            f"{name}: training {model.method} on {', '.join(model.datasets)}"
            f"{' (resuming)' if resume else ''} ..."
        )
        self._began[model.name] = time.perf_counter()
        if resume:
            self._resumed.add(model.name)
        roots = [self.out / "datasets" / d for d in model.datasets]
        kind = InProcessJob if self.settings.jobs == 1 else ProcessJob
        return kind(model, roots, self.settings, folder, resume, self.out / "logs")

    def finish_training(self, model: ModelPlan, job: TrainingJob) -> None:
        """Record ``model``'s finished training.

        Raises:
            ReproduceError: its process failed (the manifest records why).
        """
        name, params = f"train/{model.name}", self.train_params(model)
        folder = self.checkpoint(model)
        try:
            info = job.result()
        except TrainingJobError as exc:
            self.manifest.record(name, "failed", params, reason=str(exc))
            raise ReproduceError(f"{name} failed: {exc}") from exc
        wall = self._training_wall_s(model, folder)
        self.manifest.record(name, "done", params, wall_s=wall,
                             checkpoint=str(folder.relative_to(self.out)), **info)  # fmt: skip
        self.ledger.put_training(name, wall, info)
        self.say(f"{name}: step {info['step']}, loss {info['loss']}")

    def _training_wall_s(self, model: ModelPlan, folder: Path) -> float:
        """The training's wall time, s: this process's, or for a run it resumed (which trained
        only the steps after the resume) the train log's over all steps, less pauses."""
        wall = round(time.perf_counter() - self._began.pop(model.name), 1)
        if model.name not in self._resumed:
            return wall
        self._resumed.discard(model.name)
        try:
            return max(wall, trained_wall_s(folder / "train_log.jsonl"))
        except AdoptionError as exc:
            self.say(f"train/{model.name}: wall time of this process only ({exc})")
            return wall

    # -- adopt --------------------------------------------------------------------------
    def adopt(self, stage: str, source: Path) -> None:
        """``--adopt``: the finished ``bivla train`` run in ``source`` recorded as the training
        ``stage`` after :func:`.adoption.adopt`'s checks, the collections it is checked
        against made first where ``OUT`` lacks them.

        Raises:
            AdoptionError: not a training of this plan, done already, or the run differs.
        """
        found = self.ledger.progress.by_name.get(stage)
        if found is None or found.kind != "train" or found.model is None:
            trains = [s.name for s in self.ledger.progress.stages if s.kind == "train"]
            raise AdoptionError(f"{stage}: not a training of this plan (give --seeds and "
                                f"--curve as for the run); its trainings: "
                                f"{', '.join(trains)}")  # fmt: skip
        model = found.model
        if self.ledger.progress.record(found) is not None:
            raise AdoptionError(f"{stage}: done already (record at {self.records.path(stage)})")
        self.collect_missing(model)

        def put(name: str, wall: float, info: dict[str, Any]) -> None:
            folder = str(self.checkpoint(model).relative_to(self.out))
            self.manifest.record(name, "done", self.train_params(model), wall_s=wall,
                                 checkpoint=folder, **info)  # fmt: skip
            self.ledger.put_training(name, wall, info)

        collections = [self.out / "datasets" / d for d in model.datasets]
        recipe = self.ledger.progress.recipe_of(model)
        adopt(stage, source, model, self.settings, recipe, collections, self.checkpoint(model), put)
        self.manifest.save()
        self.say(f"{stage}: adopted {source} (record at {self.records.path(stage)})")

    def collect_missing(self, model: ModelPlan) -> None:
        """Collect ``model``'s datasets that have no record or whose data ``OUT`` lacks."""
        progress, pending = self.ledger.progress, []
        for plan in (p for p in self.datasets if p.name in model.datasets):
            stage = self.ledger.stage(f"collect/{plan.name}")
            record = progress.record(stage)
            if record is None or not self.ledger.present(stage, progress.output_hash(record)):
                pending.append(plan)
        if pending:
            with collection_services(self.out / "logs" / "services.log") as bus:
                for plan in pending:
                    self.collect(plan, bus)

    # -- eval ---------------------------------------------------------------------------
    def eval_name(self, model: ModelPlan, task: str, swap: bool) -> str:
        return eval_stage_name(model, task, swap)

    def eval_params(self, model: ModelPlan, task: str, swap: bool) -> dict[str, Any]:
        """The evaluation's key: its settings and its model's weights hash (from its record)."""
        stage = self.ledger.stage(self.eval_name(model, task, swap))
        return self.ledger.progress.key(stage) or {}

    def eval_config(self, model: ModelPlan, task: str, swap: bool) -> Any:
        """The :class:`~services.evaluation.evaluate.EvalConfig` of one evaluation stage."""
        from services.evaluation.evaluate import EvalConfig

        s = self.settings
        return EvalConfig(policy=self.checkpoint(model), task=task,
                          out=self.out / self.eval_name(model, task, swap), trials=s.trials,
                          seed=EVAL_SEED, workers=s.workers, instruction_swap=swap,
                          time_limit=s.time_limit, videos=s.videos,
                          method=model.method, runtime=s.runtime)  # fmt: skip

    def evaluate(self, model: ModelPlan, task: str, swap: bool) -> None:
        from services.evaluation.evaluate import evaluate

        name, params = self.eval_name(model, task, swap), self.eval_params(model, task, swap)
        blocked = self.ledger.progress.blocked_reason(self.ledger.stage(name))
        if blocked is not None:
            reason = f"{model.name} was not trained: {blocked}"
            self.manifest.record(name, "skipped", params, reason=reason)
            return
        config = self.eval_config(model, task, swap)
        if self.ledger.skip(name):
            return
        self.say(f"{name}: {eval_command(config)}")
        report = evaluate(config, say=lambda line: self.say(f"  {line}"))
        status = "done" if report["complete"] else "failed"
        self.manifest.record(name, status, params, wall_s=report["wall_time_s"],
                             report=str((config.out / "eval.json").relative_to(self.out)),
                             command=eval_command(config),
                             overall=report["overall"]["overall"]["rate"])  # fmt: skip
        if status == "done":
            self.ledger.put_evaluation(name, eval_command(config), report)
        if status == "failed":
            raise ReproduceError(f"{name}: {len(report['failures'])} worker(s) failed or it was "
                                 f"interrupted; see {config.out / 'eval.json'}")  # fmt: skip


def eval_command(config: Any) -> str:
    """The ``bivla eval`` command line equivalent to an :class:`EvalConfig`."""
    parts = [
        f"bivla eval --policy {config.policy} --task {config.task}",
        f"--trials {config.trials} --seed {config.seed} --workers {config.workers}",
        f"--videos {config.videos} --out {config.out}",
    ]
    if config.time_limit is not None:
        parts.append(f"--time-limit {config.time_limit:g}")
    if config.instruction_swap:
        parts.append("--instruction-swap")
    if config.runtime != "auto":
        parts.append(f"--runtime {config.runtime}")
    if config.method:
        parts.append(f"--method '{config.method}'")
    return " ".join(parts)
