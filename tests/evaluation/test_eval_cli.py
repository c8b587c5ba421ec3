"""``bivla eval`` from the command line: the files it writes and the JSON it prints."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from services.evaluation.report import check_report
from services.policy.runtime.backends import has_native
from services.policy.runtime.export import import_openvino

pytestmark = pytest.mark.slow


def bivla(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", *args], capture_output=True, text=True, timeout=300
    )


def test_eval_writes_the_report_table_and_prints_progress(tiny_bi_act: Path, tmp_path: Path):
    out, report_path = tmp_path / "media", tmp_path / "report.json"
    result = bivla(
        "eval",
        "--policy",
        str(tiny_bi_act),
        "--task",
        "three-ball",
        "--trials",
        "2",
        "--seed",
        "5",
        "--workers",
        "2",
        "--time-limit",
        "0.5",
        "--out",
        str(out),
        "--json",
        str(report_path),
        "--method",
        "Tiny",
        "--requery-s",
        "0.3",
        "--no-ensemble",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(report_path.read_text())
    check_report(report)
    assert report["task"] == "three-ball" and report["settings"]["workers"] == 2
    executor = report["settings"]["executor"]
    assert (executor["requery_s"], executor["ensemble"]) == (0.3, False)  # not the defaults
    assert sorted(t["seed"] for t in report["trials"]) == [5, 5, 6, 6]
    assert report["settings"]["time_limit_s"] == 0.5
    default = "openvino-bf16" if has_native(import_openvino(), "bf16") else "openvino"
    used = report["settings"]["runtime_used"]
    assert used == [default], result.stderr[-3000:]  # what answered, not "auto"
    assert (report["settings"]["runtime"], report["settings"]["batch"]) == ("auto", 8)
    assert (out / "table.md").read_text().count("| Tiny | Up |") == 1
    assert "| Tiny | Up |" in result.stdout  # the table is printed too
    progress = [line for line in result.stderr.splitlines() if line.startswith("[")]
    assert len(progress) == 4 and all("three-ball" in line for line in progress)


def test_eval_json_to_stdout_with_the_instruction_swap(tiny_bi_act: Path, tmp_path: Path):
    result = bivla(
        "eval",
        "--policy",
        str(tiny_bi_act),
        "--task",
        "two-target",
        "--trials",
        "1",
        "--workers",
        "0",
        "--time-limit",
        "0.5",
        "--instruction-swap",
        "--out",
        str(tmp_path),
        "--json",
        "-",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout)
    check_report(report)
    assert report["instruction_swap"] is True
    assert report["per_condition"]["up"]["instruction"] == "put ball downward"
    assert [t["instructed_condition"] for t in report["trials"]] == ["down", "up"]
