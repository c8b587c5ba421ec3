"""``bivla reproduce`` resumed from its stage records (results/reproduce): what is skipped,
what is redone when outputs are gone, ``--status`` and ``--report`` from the records alone.

Collection, training and evaluation are the fakes of test_reproduce.py (they write what the
real ones write, in milliseconds); the real ``--quick`` run is in
test_reproduce_records_quick.py.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest
from reproduce_fakes import TRAINED_BY, Fakes, install
from test_reproduce import reproduce_args

import services.recorder.collection.collector as collection_module
from bivla.errors import ConfigError
from services.evaluation.reproduce import ledger as ledger_module
from services.evaluation.reproduce import training
from services.evaluation.reproduce.cli import run as cli_run
from services.evaluation.reproduce.page.results import render_page
from services.evaluation.reproduce.plan import Settings, quick_settings
from services.evaluation.reproduce.records import MAX_RECORD_BYTES, RecordError, RecordStore
from services.evaluation.reproduce.stages import Options, Reproduction
from services.evaluation.reproduce.status import stage_statuses, status_json

TRAINED = 5
EVALUATED = 9
NO_CALLS: dict[str, list] = {"collect": [], "train": [], "eval": []}


@pytest.fixture()
def fakes(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Fakes:
    return install(monkeypatch, tmp_path)


def run(
    tmp_path: Path, out: str = "out", only: tuple[str, ...] = (), fresh: bool = False,
    lines: list[str] | None = None, settings: Settings | None = None,
) -> Reproduction:  # fmt: skip
    settings = settings or quick_settings()
    options = Options(tmp_path / out, tmp_path / "results.md", settings,
                      records=tmp_path / "records", only=only, fresh=fresh)  # fmt: skip
    reproduction = Reproduction(options, say=(lines if lines is not None else []).append)
    reproduction.run()
    return reproduction


def calls(fakes: Fakes) -> dict[str, list]:
    made, fakes.calls = fakes.calls, {"collect": [], "train": [], "eval": []}
    return made


def test_every_stage_writes_a_record_and_a_rerun_skips_them_all(fakes, tmp_path) -> None:
    run(tmp_path)
    made = calls(fakes)
    assert (len(made["collect"]), len(made["train"]), len(made["eval"])) == (2, TRAINED, EVALUATED)
    records = RecordStore(tmp_path / "records").all()
    assert len(records) == 2 + TRAINED + EVALUATED
    trained = records["train/bi-act-two-target"]
    assert len(trained.outputs["weights_sha256"]) == 64 and trained.results["step"] == 10
    assert trained.code_commit != "" and trained.machine["cpu_count"] >= 1
    assert trained.results["trained_by"] == TRAINED_BY  # what the checkpoint says
    evaluated = records["eval/bi-act-two-target/two-target"]
    assert evaluated.key["weights_sha256"] == trained.outputs["weights_sha256"]
    assert evaluated.results["report"]["overall"]["n"] == 2
    text = (tmp_path / "records/eval/bi-act-two-target/two-target.json").read_text()
    assert json.loads(text) == json.loads(json.dumps(json.loads(text), sort_keys=True))
    lines: list[str] = []
    run(tmp_path, lines=lines)
    assert calls(fakes) == NO_CALLS
    assert sum(": reused (record at" in line for line in lines) == 2 + TRAINED + EVALUATED


def test_a_fresh_clone_with_only_the_records_runs_nothing(fakes, tmp_path) -> None:
    run(tmp_path)
    calls(fakes)
    page = (tmp_path / "results.md").read_text()
    shutil.rmtree(tmp_path / "out")  # no datasets, no weights, no manifest: only the records
    run(tmp_path, out="elsewhere")
    assert calls(fakes) == NO_CALLS
    assert (tmp_path / "results.md").read_text() == page


def test_missing_weights_are_retrained_only_for_an_evaluation_left(fakes, tmp_path) -> None:
    run(tmp_path)
    calls(fakes)
    shutil.rmtree(tmp_path / "out" / "checkpoints")
    (tmp_path / "records/eval/bi-act-two-source/three-ball.json").unlink()
    lines: list[str] = []
    run(tmp_path, lines=lines)
    made = calls(fakes)
    assert made["collect"] == []
    assert made["train"] == [("bi-act-two-source", False)]
    # new weights: the model's other evaluation is redone too, so both rows are of one model
    assert sorted(task for _, task, _ in made["eval"]) == ["three-ball", "two-source"]
    said = [line for line in lines if " missing (record at" in line]
    assert said == [
        f"train/bi-act-two-source: weights of bi-act-two-source missing (record at "
        f"{tmp_path / 'records/train/bi-act-two-source.json'}); retraining: ~0 s"
    ]


def test_missing_data_is_collected_again_only_for_a_training_left(fakes, tmp_path) -> None:
    run(tmp_path)
    calls(fakes)
    shutil.rmtree(tmp_path / "out")
    (tmp_path / "records/train/bi-act-two-target.json").unlink()
    lines: list[str] = []
    run(tmp_path, lines=lines)
    made = calls(fakes)
    assert [tasks for tasks, _, _ in made["collect"]] == [("two-target",)]
    assert [name for name, _ in made["train"]] == ["bi-act-two-target"]
    assert any(line.startswith("collect/two-target: dataset missing") for line in lines)


def test_data_collected_again_in_other_bytes_keeps_the_trainings_done(fakes, tmp_path) -> None:
    # another machine or install: the same settings collect the same demonstrations, but a
    # few video pixels differ; only the training left trains on them, and each record says
    # which bytes it read
    run(tmp_path)
    calls(fakes)
    store = RecordStore(tmp_path / "records")
    first = store.get("collect/two-target").outputs["data_sha256"]  # type: ignore[union-attr]
    assert len(first) == 64
    shutil.rmtree(tmp_path / "out")
    (tmp_path / "records/train/bi-act-two-target.json").unlink()
    fakes.install = "second"
    run(tmp_path, out="elsewhere")
    made = calls(fakes)
    assert [name for name, _ in made["train"]] == ["bi-act-two-target"]
    assert {task for name, task, _ in made["eval"]} == {"two-target"}
    store = RecordStore(tmp_path / "records")
    second = store.get("collect/two-target").outputs["data_sha256"]  # type: ignore[union-attr]
    assert second not in (None, first)
    read = {name: r.results["data_sha256"] for name, r in store.all().items() if "train/" in name}
    assert read["train/bi-act-two-target"] == {"two-target": second}
    assert read["train/bi-vla-minilm-two-target"] == {"two-target": first}
    run(tmp_path, out="elsewhere")
    assert calls(fakes) == NO_CALLS


def test_a_new_recipe_default_retrains_every_model(fakes, tmp_path, monkeypatch) -> None:
    run(tmp_path)
    calls(fakes)
    trained = RecordStore(tmp_path / "records").get("train/bi-act-two-target")
    assert trained is not None
    assert trained.key["recipe"]["training"]["lr"] == 1e-4
    assert trained.key["recipe"]["policy"]["n_decoder_layers"] == 1  # --quick's tiny model
    assert "seed" not in trained.key["recipe"]["training"]  # in the key already, once
    # as if a default of `bivla train` had changed in the code: no old training counts
    old = training.train_config

    def shifted(settings: Settings, seed: int = 0) -> object:
        return dataclasses.replace(old(settings, seed), image_shift=2)

    monkeypatch.setattr(training, "train_config", shifted)
    run(tmp_path)
    made = calls(fakes)
    assert made["collect"] == [] and len(made["train"]) == TRAINED
    assert len(made["eval"]) == EVALUATED


def test_an_option_added_later_is_left_out_of_the_key_while_off(
    fakes, tmp_path, monkeypatch
) -> None:
    # `paint_balls` came after records had been made, at 0 then: off, it is not in the key,
    # so those records count for a recipe with it off; on (the default) is another recipe
    default = training.train_config

    def unpainted(settings: Settings, seed: int = 0) -> object:
        return dataclasses.replace(default(settings, seed), paint_balls=0.0)

    monkeypatch.setattr(training, "train_config", unpainted)
    run(tmp_path)
    calls(fakes)
    trained = RecordStore(tmp_path / "records").get("train/bi-act-two-target")
    assert trained is not None and "paint_balls" not in trained.key["recipe"]["training"]
    monkeypatch.setattr(training, "train_config", default)
    run(tmp_path)
    assert len(calls(fakes)["train"]) == TRAINED
    trained = RecordStore(tmp_path / "records").get("train/bi-act-two-target")
    assert trained is not None and trained.key["recipe"]["training"]["paint_balls"] == 0.5


def test_another_training_seed_trains_every_configuration_again_beside_the_first(
    fakes, tmp_path
) -> None:
    run(tmp_path)
    calls(fakes)
    run(tmp_path, settings=quick_settings(seeds=(0, 1)))  # seed 0's records still count
    made = calls(fakes)
    assert made["collect"] == [] and len(made["train"]) == TRAINED
    assert all(name.endswith("-seed-1") for name, _ in made["train"])
    assert len(made["eval"]) == EVALUATED
    records = RecordStore(tmp_path / "records")
    first, second = (
        records.get("train/bi-act-two-target"),
        records.get("train/bi-act-two-target-seed-1"),
    )
    assert first is not None and second is not None
    assert (first.key["seed"], second.key["seed"]) == (0, 1)
    assert first.key["recipe"] == second.key["recipe"]  # the same recipe, another seed
    page = (tmp_path / "results.md").read_text()
    assert "bivla reproduce --quick --seeds 0,1" in page
    assert "| Bi-ACT, seed 1 |" in page
    assert "8 training configurations x 2 training seeds (0, 1): 16 trainings" in page
    # the fakes place every Up trial and no Down trial: 50 % each run
    assert "- `bi-act-two-target`, seeds 0/1: 50 / 50; median 50, worst 50 (of 2 run)" in page


def test_only_runs_the_stages_named_and_what_they_need(fakes, tmp_path) -> None:
    run(tmp_path, only=("eval/bi-act-two-source/*",))
    made = calls(fakes)
    assert [tasks for tasks, _, _ in made["collect"]] == [("two-source",)]
    assert made["train"] == [("bi-act-two-source", False)]
    assert sorted(task for _, task, _ in made["eval"]) == ["three-ball", "two-source"]
    page = (tmp_path / "results.md").read_text()
    assert "--only eval/bi-act-two-target/two-target`" in page


def test_fresh_redoes_every_stage_in_spite_of_the_records(fakes, tmp_path) -> None:
    run(tmp_path)
    calls(fakes)
    run(tmp_path, fresh=True)
    made = calls(fakes)
    assert (len(made["collect"]), len(made["train"]), len(made["eval"])) == (2, TRAINED, EVALUATED)


def test_status_and_report_read_the_records_alone(fakes, tmp_path, capsys) -> None:
    records, page = tmp_path / "records", tmp_path / "page.md"
    flags = ["--quick", "--out", str(tmp_path / "nothing"), "--records", str(records)]
    assert cli_run(reproduce_args([*flags, "--status", "--json"])) == 0
    before = json.loads(capsys.readouterr().out)
    assert before["done"] == 0 and before["left"] == 2 + TRAINED + EVALUATED
    assert before["blocked"] == 3 + 4  # the DistilBERT and SigLIP trainings, their evaluations
    assert all(s["estimate_s"] > 0 for s in before["stages"] if s["state"] == "left")
    run(tmp_path)
    calls(fakes)
    shutil.rmtree(tmp_path / "out")
    assert cli_run(reproduce_args([*flags, "--status"])) == 0
    text = capsys.readouterr().out
    assert f"records: {records}: {2 + TRAINED + EVALUATED} done, 0 left, 7 blocked" in text
    assert cli_run(reproduce_args([*flags, "--report", "--results", str(page)])) == 0
    assert capsys.readouterr().out.strip() == str(page)
    assert calls(fakes) == NO_CALLS
    assert page.read_text() == (tmp_path / "results.md").read_text()
    assert "**16 of 23 stages done**" in page.read_text()


def test_other_records_write_their_page_in_out_not_the_committed_one(
    fakes, tmp_path, monkeypatch, capsys
) -> None:  # fmt: skip
    run(tmp_path)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "somewhere"
    assert cli_run(reproduce_args(["--out", str(out), "--records", "records", "--report"])) == 0
    assert capsys.readouterr().out.strip() == str(out / "results.md")
    assert (out / "results.md").is_file() and not (tmp_path / "docs").exists()


def test_the_estimates_come_from_similar_records(fakes, tmp_path) -> None:
    run(tmp_path, only=("eval/bi-act-two-target/*",))
    options = Options(tmp_path / "out", tmp_path / "results.md", quick_settings(),
                      records=tmp_path / "records")  # fmt: skip
    lines = {s.stage: s for s in stage_statuses(Reproduction(options, say=print).ledger.progress)}
    assert lines["train/bi-act-two-target"].state == "done"
    assert lines["train/bi-act-two-source"].basis == "1 similar record(s)"
    assert lines["eval/bi-act-two-source/two-source"].basis == "1 similar record(s)"
    assert lines["collect/two-source"].basis == "1 similar record(s)"
    assert lines["train/bi-vla-siglip-two-source"].state == "blocked"
    left = [s for s in lines.values() if s.state == "left"]
    assert len(left) == 1 + 4 + 8
    data = status_json(list(lines.values()), "r")
    assert data["estimate_left_s"] == pytest.approx(sum(s.estimate_s for s in left), abs=0.1)


def test_a_training_of_another_recipe_is_no_estimate_for_this_one(fakes, tmp_path) -> None:
    run(tmp_path, only=("train/bi-act-two-target",))
    path = tmp_path / "records/train/bi-act-two-target.json"
    data = json.loads(path.read_text())
    data["key"]["recipe"]["training"]["image_shift"] += 1  # a faster or slower recipe
    path.write_text(json.dumps(data))
    options = Options(tmp_path / "out", tmp_path / "results.md", quick_settings(),
                      records=tmp_path / "records")  # fmt: skip
    lines = {s.stage: s for s in stage_statuses(Reproduction(options, say=print).ledger.progress)}
    assert lines["train/bi-act-two-target"].state == "left"
    assert lines["train/bi-act-two-source"].basis == "0.6 s per tiny step"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "not JSON"),
        ('{"schema": "other"}', "not a bivla-stage-record/1 record"),
        ("x" * (MAX_RECORD_BYTES + 1), f"over {MAX_RECORD_BYTES}"),
        ("edit", "field 'wall_s' missing or not int or float"),
    ],
)
def test_a_bad_record_is_refused_naming_its_file(fakes, tmp_path, content, message) -> None:
    run(tmp_path)
    path = tmp_path / "records/train/bi-act-two-target.json"
    if content == "edit":
        data = json.loads(path.read_text())
        data["wall_s"] = "fast"
        content = json.dumps(data)
    path.write_text(content)
    for action in (lambda: run(tmp_path), lambda: render_page(RecordStore(path.parents[1]),
                                                              quick_settings())):  # fmt: skip
        with pytest.raises(RecordError, match=message) as caught:
            action()
        assert str(path) in str(caught.value)


def test_a_record_under_another_name_is_refused(fakes, tmp_path) -> None:
    run(tmp_path)
    records = tmp_path / "records"
    shutil.copy(records / "train/bi-act-two-source.json", records / "train/bi-act-two-target.json")
    with pytest.raises(RecordError, match="holds the record of 'train/bi-act-two-source'"):
        RecordStore(records).all()


def test_an_evaluation_too_large_for_a_record_keeps_its_tallies(fakes, tmp_path, monkeypatch):
    import services.evaluation.evaluate as evaluate_module

    real = fakes.evaluate

    def wordy(config, say=None):
        report = real(config, say)
        for trial in report["trials"]:
            trial["fault"] = "x" * MAX_RECORD_BYTES
        return report

    monkeypatch.setattr(evaluate_module, "evaluate", wordy)
    run(tmp_path, only=("eval/bi-act-two-target/two-target",))
    kept = RecordStore(tmp_path / "records").get("eval/bi-act-two-target/two-target")
    assert kept is not None and kept.results["report"]["trials"] == []
    assert kept.results["report"]["trials_left_out"] == 2
    assert kept.results["report"]["overall"]["n"] == 2


def test_json_goes_with_status_only() -> None:
    with pytest.raises(ConfigError, match="--json: only with --status"):
        cli_run(reproduce_args(["--quick", "--json"]))


def test_the_curve_is_a_table_per_point_and_seed_and_a_chart_of_the_medians(
    fakes, tmp_path
) -> None:  # fmt: skip
    settings = quick_settings(curve=(2,), seeds=(0, 1))
    run(tmp_path, settings=settings, only=("collect/*",))
    page = render_page(RecordStore(tmp_path / "records"), settings)
    assert "## Beyond the paper: success against the number of demonstrations" in page
    assert "| 2 | 1 | not run | not run | not run |" in page
    assert "No point of the curve has been run yet." in page and "```mermaid" not in page
    run(tmp_path, settings=settings, only=("eval/bi-vla-minilm-two-target-2-demos*",))
    assert (("two-target",), 2, 0) in fakes.calls["collect"]  # the point's own data
    page = render_page(RecordStore(tmp_path / "records"), settings)
    # the fakes place every Up trial and no Down one: 1 of 2 per run
    assert "| 2 | 0 | 1/1 | 0/1 | 50 [" in page and "| 2 | 1 | 1/1 | 0/1 | 50 [" in page
    assert "| 1 | 0 | not run |" in page  # the point at --demos is the per-task model's
    assert 'x-axis "demonstrations per condition" [2]' in page and "line [50.0]" in page
    assert "--curve 2" in page
    assert (
        "bi-vla-minilm-two-target-2-demos"
        not in page.split("## Two-Source")[0].split("## Two-Target")[1]
    )  # not a row of the paper's Two-Target table


def test_records_name_the_commit_the_run_began_with(fakes: Fakes, tmp_path, monkeypatch) -> None:
    checkout = {"head": "a" * 40}
    monkeypatch.setattr(ledger_module, "code_commit", lambda: checkout["head"])
    collect = fakes.collect

    def collect_then_commit(*args, **kwargs):
        checkout["head"] = "b" * 40  # a commit while the run goes on: its process runs the old code
        return collect(*args, **kwargs)

    monkeypatch.setattr(collection_module, "run_collection", collect_then_commit)
    run(tmp_path)
    commits = {record.code_commit for record in RecordStore(tmp_path / "records").all().values()}
    assert commits == {"a" * 40}
