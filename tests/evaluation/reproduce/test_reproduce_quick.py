"""``bivla reproduce --quick`` end to end: real demonstrations through a robot service, tiny
models, short trials. CI checks the files and their schema, not the success rates."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.evaluation.report import check_report

pytestmark = [pytest.mark.slow, pytest.mark.network]

TRAINED = (
    "bi-act-two-target",
    "bi-act-two-source",
    "bi-vla-minilm-two-target",
    "bi-vla-minilm-two-source",
    "bi-vla-mix-minilm",
)
EVALUATED = 9


def reproduce(out: Path) -> tuple[subprocess.CompletedProcess, float]:
    begin = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "reproduce", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    return result, time.monotonic() - begin


@pytest.mark.timeout(1200)
def test_reproduce_quick_runs_every_stage_and_reuses_them(tmp_path: Path) -> None:
    out = tmp_path / "quick"
    result, took = reproduce(out)  # HF_HOME is an empty cache here: no SigLIP, no DistilBERT
    assert result.returncode == 0, result.stderr[-4000:]
    print(f"bivla reproduce --quick took {took:.0f} s")
    manifest = json.loads((out / "manifest.json").read_text())
    stages = manifest["stages"]
    status = {name: record["status"] for name, record in stages.items()}
    assert status["collect/two-target"] == status["collect/two-source"] == "done"
    assert all(status[f"train/{name}"] == "done" for name in TRAINED)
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
    assert "training" not in again.stderr and again.stderr.count(": reused") >= 2 + 5 + 9
    assert took_again < took
