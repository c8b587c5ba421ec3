"""``bivla reproduce --jobs N``: trainings at once, each in a process of its own, talking JSON.

The scheduling runs on the fakes of test_reproduce.py, with a process job that finishes only
after a few polls; the real child process trains in test_reproduce_quick.py (``--jobs 2``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import ClassVar

import pytest
from reproduce_fakes import Fakes, install
from test_reproduce import reproduce_args

from bivla.errors import ConfigError
from services.evaluation.reproduce import stages
from services.evaluation.reproduce.cli import _command as run_command
from services.evaluation.reproduce.cli import settings_from
from services.evaluation.reproduce.plan import models, quick_settings
from services.evaluation.reproduce.records import RecordStore
from services.evaluation.reproduce.stages import Options, ReproduceError, Reproduction
from services.evaluation.reproduce.status import StageStatus, status_json, status_text
from services.evaluation.reproduce.training_jobs import (
    MAX_JOB_BYTES,
    TrainingJobError,
    job_spec,
    main,
    parse_spec,
    read_json,
)

TRAINED, EVALUATED = 5, 9


class SlowJob:
    """A training that takes ``POLLS`` polls; counts how many run at once."""

    POLLS = 3
    fakes = Fakes()
    running: ClassVar[set[str]] = set()
    most = 0
    stopped: ClassVar[list[str]] = []
    failing: str | None = None

    def __init__(self, model, roots, settings, out, resume, logs) -> None:
        self.name, self.polls = model.name, 0
        self.info = SlowJob.fakes.train(model, roots, settings, out, resume)
        SlowJob.running.add(self.name)
        SlowJob.most = max(SlowJob.most, len(SlowJob.running))

    def done(self) -> bool:
        self.polls += 1
        if self.polls >= self.POLLS or self.name == SlowJob.failing:
            SlowJob.running.discard(self.name)
            return True
        return False

    def result(self) -> dict:
        if self.name == SlowJob.failing:
            raise TrainingJobError(f"the training process exited with code 1; log {self.name}")
        return self.info

    def stop(self) -> None:
        SlowJob.stopped.append(self.name)
        SlowJob.running.discard(self.name)


@pytest.fixture()
def slow_jobs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Fakes:
    fakes = install(monkeypatch, tmp_path)
    monkeypatch.setattr(stages, "ProcessJob", SlowJob)
    monkeypatch.setattr(stages, "POLL_S", 0.0)
    SlowJob.fakes, SlowJob.running, SlowJob.most = fakes, set(), 0
    SlowJob.stopped, SlowJob.failing = [], None
    return fakes


def reproduction(tmp_path: Path, jobs: int) -> Reproduction:
    options = Options(tmp_path / "out", tmp_path / "results.md", quick_settings(jobs=jobs),
                      records=tmp_path / "records")  # fmt: skip
    return Reproduction(options, say=lambda line: None)


def test_two_jobs_train_two_models_at_once_and_record_every_stage(slow_jobs, tmp_path) -> None:
    reproduction(tmp_path, jobs=2).run()
    assert SlowJob.most == 2
    assert len(slow_jobs.calls["train"]) == TRAINED and len(slow_jobs.calls["eval"]) == EVALUATED
    records = RecordStore(tmp_path / "records").all()
    assert len([n for n in records if n.startswith("train/")]) == TRAINED
    assert len([n for n in records if n.startswith("eval/")]) == EVALUATED
    # each model's evaluations after its training, in the order the trainings finished
    trained = [name for name, _ in slow_jobs.calls["train"]]
    evaluated = list(dict.fromkeys(name for name, _, _ in slow_jobs.calls["eval"]))
    assert evaluated == [name for name in trained if name in evaluated]
    assert len(evaluated) == TRAINED


def test_a_failed_training_stops_the_others_and_is_recorded(slow_jobs, tmp_path) -> None:
    SlowJob.failing = "bi-act-two-target"
    run = reproduction(tmp_path, jobs=2)
    with pytest.raises(ReproduceError, match="train/bi-act-two-target failed: the training"):
        run.run()
    assert run.manifest.stages["train/bi-act-two-target"]["status"] == "failed"
    assert SlowJob.stopped == ["bi-act-two-source"]  # the one beside it; it resumes next time
    assert run.manifest.stages["train/bi-act-two-source"]["status"] == "running"


def test_a_job_spec_goes_through_json_unchanged(tmp_path: Path) -> None:
    settings = quick_settings(jobs=2, seeds=(0, 3), curve=(2,))
    for model in (models(settings, siglip=False)[1], models(settings, siglip=False)[-1]):
        spec = job_spec(model, [tmp_path / "a"], settings, tmp_path / "o", True)
        spec = json.loads(json.dumps(spec))
        assert parse_spec(spec) == (model, [tmp_path / "a"], settings, tmp_path / "o", True)
    assert model.curve == 2  # a curve point's model, its field included


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda s: s.pop("model"), "KeyError: 'model'"),
        (lambda s: s["settings"].update(jobs=0), "jobs=0: must be at least 1"),
        (lambda s: s["model"].update(colour="red"), "TypeError"),
    ],
)
def test_a_bad_job_spec_is_refused_naming_what(change, message: str, tmp_path: Path) -> None:
    settings = quick_settings()
    spec = job_spec(models(settings, siglip=False)[0], [tmp_path], settings, tmp_path, False)
    change(spec)
    with pytest.raises(TrainingJobError, match=re.escape(message)):
        parse_spec(spec)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", "not JSON"),
        ("[1]", "not a JSON object"),
        (" " * (MAX_JOB_BYTES + 1), "larger"),
    ],
)
def test_a_bad_job_file_is_refused_naming_it(text: str, message: str, tmp_path: Path) -> None:
    path = tmp_path / "train-x.job.json"
    path.write_text(text)
    with pytest.raises(TrainingJobError, match=f"{re.escape(str(path))}: .*{message}"):
        read_json(path)


def test_the_child_wants_exactly_one_spec_file(capsys) -> None:
    assert main([]) == 2
    usage = "usage: python -m services.evaluation.reproduce.training_jobs SPEC"
    assert usage in capsys.readouterr().err


def test_an_interrupted_child_exits_130_without_a_result(tmp_path: Path, monkeypatch) -> None:
    from services.evaluation.reproduce import training

    def interrupted(*args) -> dict:
        raise KeyboardInterrupt  # as the training loop raises it after saving its step

    monkeypatch.setattr(training, "train_model", interrupted)
    settings = quick_settings()
    spec = tmp_path / "train-x.job.json"
    model = models(settings, siglip=False)[0]
    spec.write_text(json.dumps(job_spec(model, [tmp_path], settings, tmp_path / "o", False)))
    assert main([str(spec)]) == 130
    assert not (tmp_path / "train-x.result.json").exists()


def test_jobs_is_a_setting_of_the_command_line() -> None:
    assert settings_from(reproduce_args(["--jobs", "2"])).jobs == 2
    with pytest.raises(ConfigError, match=re.escape("jobs=0: must be at least 1")):
        settings_from(reproduce_args(["--jobs", "0"]))


def test_status_estimates_the_wall_time_with_jobs_trainings_at_once() -> None:
    lines = [
        StageStatus("collect/two-target", "left", estimate_s=60.0, basis="x"),
        StageStatus("train/a", "left", estimate_s=3000.0, basis="x"),
        StageStatus("train/b", "rebuild", estimate_s=3000.0, basis="x"),
        StageStatus("eval/a/two-target", "left", estimate_s=300.0, basis="x"),
        StageStatus("train/c", "done", wall_s=3000.0),
    ]
    one, two = status_json(lines, "r"), status_json(lines, "r", jobs=2)
    assert one["estimate_left_s"] == one["estimate_wall_s"] == two["estimate_left_s"] == 6360.0
    assert two["estimate_wall_s"] == 60 + 3000 + 300
    assert status_text(lines, "r", jobs=2).endswith("estimated ~1.8 h left (~56 min with --jobs 2)")


def test_the_run_command_of_a_record_names_threads_jobs_and_seeds() -> None:
    args = reproduce_args(["--threads", "1", "--jobs", "2", "--seeds", "0,1,2"])
    assert "--threads 1 --jobs 2" in run_command(args) and "--seeds 0,1,2" in run_command(args)
