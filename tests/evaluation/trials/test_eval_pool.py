"""Worker processes: results as JSON lines, failures with their stderr, Ctrl-C stops them."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.evaluation.report import check_report
from services.evaluation.trials.pool import deal, run_trials
from services.evaluation.trials.results import TrialSpec
from services.evaluation.trials.worker import Job

pytestmark = pytest.mark.slow  # every worker imports torch and mujoco: seconds each


def spec(condition: str, seed: int) -> TrialSpec:
    return TrialSpec(condition, seed, f"put ball {condition}ward")


def test_deal_is_round_robin() -> None:
    specs = [spec("up", i) for i in range(5)]
    assert [[s.seed for s in share] for share in deal(specs, 2)] == [[0, 2, 4], [1, 3]]
    assert len(deal(specs[:1], 4)) == 1


def test_a_job_crosses_to_a_worker_as_json_with_its_executor_settings() -> None:
    job = Job("ckpt", "two-source", [spec("up", 3)], 5.0, "cpu", 1, 2, {"requery_s": 0.4})
    assert Job.from_json(json.loads(json.dumps(job.to_json()))) == job


def test_two_workers_return_every_trial(tiny_bi_act: Path) -> None:
    seen: list[tuple[str, int, int]] = []
    specs = [spec("up", 0), spec("up", 1), spec("down", 0), spec("down", 1)]
    pool = run_trials(
        Job(str(tiny_bi_act), "two-target", time_limit=0.5),
        specs,
        2,
        lambda r, w: seen.append((r.condition, r.seed, w)),
    )
    assert not pool.failures and not pool.interrupted
    assert sorted((c, s) for c, s, _ in seen) == [("down", 0), ("down", 1), ("up", 0), ("up", 1)]
    assert {w for *_, w in seen} == {0, 1}
    assert all(r.joints is not None for r in pool.results)  # trajectories crossed as JSON


def test_a_failed_worker_is_reported_and_its_trials_kept(tiny_bi_act: Path) -> None:
    specs = [spec("up", 0), TrialSpec("sideways", 0, "put ball sideways")]
    pool = run_trials(
        Job(str(tiny_bi_act), "two-target", time_limit=0.5), specs, 1, lambda r, w: None
    )
    assert [(r.condition, r.seed) for r in pool.results] == [("up", 0)]
    [failure] = pool.failures
    assert failure.returncode == 1 and failure.unfinished == 1
    assert "sideways" in failure.stderr_tail


def test_a_worker_that_cannot_load_its_policy_is_reported(tmp_path: Path) -> None:
    pool = run_trials(
        Job(str(tmp_path / "nothing"), "two-target"), [spec("up", 0)], 1, lambda r, w: None
    )
    [failure] = pool.failures
    assert failure.returncode != 0 and failure.unfinished == 1
    assert "nothing" in failure.stderr_tail


def test_in_process_failures_keep_the_finished_trials(tiny_bi_act: Path) -> None:
    specs = [spec("up", 0), TrialSpec("sideways", 0, "put ball sideways")]
    pool = run_trials(
        Job(str(tiny_bi_act), "two-target", time_limit=0.5), specs, 0, lambda r, w: None
    )
    assert len(pool.results) == 1 and "sideways" in pool.failures[0].stderr_tail


def _workers_of(checkpoint: Path) -> list[int]:
    """Pids of live evaluation workers of ``checkpoint`` (their command line names it)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"services.evaluation.trials.worker" in cmdline and str(checkpoint).encode() in cmdline:
            pids.append(int(entry.name))
    return pids


def test_ctrl_c_stops_the_workers_and_keeps_the_finished_trials(
    tiny_bi_act: Path, tmp_path: Path
) -> None:
    out = tmp_path / "eval"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bivla.cli.main",
            "eval",
            "--policy",
            str(tiny_bi_act),
            "--task",
            "two-target",
            "--trials",
            "5000",  # far more than can finish before the SIGINT lands
            "--workers",
            "2",
            "--time-limit",
            "0.5",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        for line in process.stderr:  # type: ignore[union-attr]
            if line.startswith("[2/"):
                break
        assert len(_workers_of(tiny_bi_act)) == 2
        process.send_signal(signal.SIGINT)
        process.wait(30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, process.stderr.read()  # type: ignore[union-attr]
    report = json.loads((out / "eval.json").read_text())
    check_report(report)
    assert report["complete"] is False and 2 <= report["overall"]["n"] < 10_000
    deadline = time.monotonic() + 5
    while _workers_of(tiny_bi_act) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _workers_of(tiny_bi_act) == []
