"""``bivla reproduce --quick`` spread over two machines: the first runs every stage and writes
its records; the second, a fresh output folder holding only a copy of the records (no data, no
weights: a fresh clone), runs nothing, says everything is done and writes the same page."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from services.evaluation.reproduce.records import MAX_RECORD_BYTES, RecordStore

pytestmark = [pytest.mark.slow, pytest.mark.network]

STAGES_DONE = 2 + 5 + 9


def reproduce(*flags: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "reproduce", "--quick", *flags],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip


@pytest.mark.timeout(1200)
def test_a_second_machine_with_only_the_records_runs_nothing(tmp_path: Path) -> None:
    first = reproduce("--out", str(tmp_path / "one"))  # HF_HOME is empty: no SigLIP
    assert first.returncode == 0, first.stderr[-4000:]
    records = tmp_path / "one" / "records"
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

    copied = tmp_path / "clone" / "records"
    shutil.copytree(records, copied)
    flags = ("--out", str(tmp_path / "two"), "--records", str(copied))
    second = reproduce(*flags, "--results", str(tmp_path / "one" / "again.md"))
    assert second.returncode == 0, second.stderr[-4000:]
    assert second.stderr.count(": reused (record at") == STAGES_DONE
    assert "training" not in second.stderr and "bivla collect" not in second.stderr
    assert not (tmp_path / "two" / "checkpoints").exists()
    status = reproduce(*flags, "--status", "--json")
    assert status.returncode == 0, status.stderr[-4000:]
    data = json.loads(status.stdout)
    assert (data["done"], data["left"]) == (STAGES_DONE, 0)
    report_page = reproduce(*flags, "--report", "--results", str(tmp_path / "report.md"))
    assert report_page.returncode == 0, report_page.stderr[-4000:]
    again, report = (tmp_path / "one/again.md").read_text(), (tmp_path / "report.md").read_text()
    assert again == report and f"**{STAGES_DONE} of 23 stages done**" in report
