"""``bivla reproduce --quick`` end to end: real demonstrations through a robot service, tiny
models, short trials. CI checks the files and their schema, not the success rates; then the
run spread over two machines: a fresh output folder holding only a copy of the first run's
stage records (no data, no weights: a fresh clone) runs nothing, says everything is done and
writes the same page. One quick run serves both (it is most of the test's time)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.evaluation.report import check_report
from services.evaluation.reproduce.records import MAX_RECORD_BYTES, RecordStore

pytestmark = [pytest.mark.slow, pytest.mark.network]

TRAINED = (
    "bi-act-two-target",
    "bi-act-two-source",
    "bi-vla-minilm-two-target",
    "bi-vla-minilm-two-source",
    "bi-vla-mix-minilm",
)
EVALUATED = 9
STAGES_DONE = 2 + len(TRAINED) + EVALUATED


def reproduce(out: Path, *flags: str) -> tuple[subprocess.CompletedProcess, float]:
    begin = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "reproduce", "--quick", "--out", str(out),
         *flags],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    return result, time.monotonic() - begin


@pytest.mark.timeout(1200)
def test_reproduce_quick_runs_every_stage_and_reuses_them(tmp_path: Path) -> None:
    out = tmp_path / "quick"
    # two trainings at once, each in a child process; HF_HOME is an empty cache here: no
    # SigLIP, no DistilBERT
    result, took = reproduce(out, "--jobs", "2")
    assert result.returncode == 0, result.stderr[-4000:]
    print(f"bivla reproduce --quick took {took:.0f} s")
    manifest = json.loads((out / "manifest.json").read_text())
    stages = manifest["stages"]
    status = {name: record["status"] for name, record in stages.items()}
    assert status["collect/two-target"] == status["collect/two-source"] == "done"
    assert all(status[f"train/{name}"] == "done" for name in TRAINED)
    assert all((out / f"logs/train-{name}.result.json").is_file() for name in TRAINED)
    assert status["train/bi-vla-siglip-two-target"] == "skipped"
    assert "siglip" in stages["train/bi-vla-siglip-two-target"]["reason"]
    evals = [name for name, s in status.items() if name.startswith("eval/") and s == "done"]
    assert len(evals) == EVALUATED
    videos = plots = 0
    for name in evals:
        folder = out / name
        report = json.loads((folder / "eval.json").read_text())
        check_report(report)
        assert report["overall"]["n"] == 2 and report["complete"]  # 1 trial per condition
        assert (folder / "table.md").read_text().startswith("### ")
        videos += len(list((folder / "videos").glob("*.mp4")))
        plots += (folder / "joints.png").exists()
    assert videos > 0 and plots > 0
    page = (out / "results.md").read_text()
    assert result.stdout.strip() == str(out / "results.md")
    for title in (
        "Training configurations",
        "Two-Target (language",
        "Two-Source (vision",
        "unlearned 3-ball",
        "## Cost",
        "How these numbers were made",
    ):
        assert title in page

    again, took_again = reproduce(out)
    assert again.returncode == 0, again.stderr[-4000:]
    assert "training" not in again.stderr and again.stderr.count(": reused") >= STAGES_DONE
    assert took_again < took
    check_records(out / "records")
    a_second_machine_with_only_the_records_runs_nothing(out, tmp_path)
    a_run_trained_by_hand_is_adopted_as_its_training(out, tmp_path)


def check_records(records: Path) -> None:
    found = RecordStore(records).all()
    assert len(found) == STAGES_DONE
    assert all(p.stat().st_size < MAX_RECORD_BYTES for p in records.rglob("*.json"))
    assert len(found["collect/two-target"].outputs["data_sha256"]) == 64
    trained = found["train/bi-vla-minilm-two-target"]
    assert len(trained.outputs["weights_sha256"]) == 64 and trained.results["train_log"]
    report = found["eval/bi-vla-minilm-two-target/two-target"].results["report"]
    assert report["overall"]["n"] == 2 and report["policy"]["path"] == (
        "checkpoints/bi-vla-minilm-two-target"
    )


def a_second_machine_with_only_the_records_runs_nothing(out: Path, tmp_path: Path) -> None:
    copied = tmp_path / "clone" / "records"
    shutil.copytree(out / "records", copied)
    second_out, flags = tmp_path / "two", ("--records", str(copied))
    second, _ = reproduce(second_out, *flags, "--results", str(tmp_path / "again.md"))
    assert second.returncode == 0, second.stderr[-4000:]
    assert second.stderr.count(": reused (record at") == STAGES_DONE
    assert "training" not in second.stderr and "bivla collect" not in second.stderr
    assert not (second_out / "checkpoints").exists()
    status, _ = reproduce(second_out, *flags, "--status", "--json")
    assert status.returncode == 0, status.stderr[-4000:]
    data = json.loads(status.stdout)
    assert (data["done"], data["left"]) == (STAGES_DONE, 0)
    page, _ = reproduce(second_out, *flags, "--report", "--results", str(tmp_path / "report.md"))
    assert page.returncode == 0, page.stderr[-4000:]
    again, report = (tmp_path / "again.md").read_text(), (tmp_path / "report.md").read_text()
    assert again == report and f"**{STAGES_DONE} of 23 stages done**" in report


def a_run_trained_by_hand_is_adopted_as_its_training(out: Path, tmp_path: Path) -> None:
    # as if `bivla train` had made this model outside the reproduction: its record gone
    records, stage = tmp_path / "adopting" / "records", "train/bi-vla-minilm-two-target"
    shutil.copytree(out / "records", records)
    original = RecordStore(records).get(stage)
    RecordStore(records).path(stage).unlink()
    by_hand = tmp_path / "by-hand"
    shutil.copytree(out / "checkpoints" / "bi-vla-minilm-two-target", by_hand)
    flags = ("--records", str(records), "--results", str(tmp_path / "adopted.md"))
    adopted, _ = reproduce(out, *flags, "--adopt", f"{stage}={by_hand}")
    assert adopted.returncode == 0, adopted.stderr[-4000:]
    record = RecordStore(records).get(stage)
    assert original is not None and record is not None
    assert (record.key, record.outputs) == (original.key, original.outputs)
    # the commit that trained it, not only the adopting run's (the record's code_commit)
    assert record.results["trained_by"] == original.results["trained_by"]
    assert [e["from_step"] for e in record.results["trained_by"]] == [0]
    assert f"adopted from {by_hand}" in record.command
    again, _ = reproduce(out, *flags, "--adopt", f"{stage}={by_hand}")
    assert again.returncode != 0 and "done already" in again.stderr
