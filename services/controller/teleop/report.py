"""Runs the ``bivla teleop`` jobs and prints their summary (a table, or JSON with ``--json``)."""

from __future__ import annotations

import json
import os
from collections import defaultdict
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Final

import numpy as np

from bivla.joints import JOINT_NAMES
from services.controller.teleop.episodes import EpisodeResult, bench_loop, run_episode

SUCCESS_TARGET: Final = 0.95
PHASES: Final = ("pick", "move", "place")


def _run(job: tuple[str, str, int, str, int | None]) -> EpisodeResult:
    task, condition, seed, clock, counts = job
    return run_episode(task, condition, seed, clock, encoder_counts=counts)


def run_jobs(
    jobs: Sequence[tuple[str, str, int]], clock: str, workers: int, counts: int | None = None
) -> list[EpisodeResult]:
    """Run every (task, condition, seed) episode, ``workers`` at a time."""
    full = [(t, c, s, clock, counts) for t, c, s in jobs]
    if workers <= 1:
        return [_run(j) for j in full]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_run, full))


def summarise(results: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """One summary per (task, condition): rates, pooled tracking and force figures."""
    groups: dict[tuple[str, str], list[EpisodeResult]] = defaultdict(list)
    for r in results:
        groups[(r.task, r.condition)].append(r)
    return [_summary(task, cond, rs) for (task, cond), rs in groups.items()]


def _summary(task: str, condition: str, rs: list[EpisodeResult]) -> dict[str, Any]:
    ticks = np.array([r.quality.ticks for r in rs], dtype=float)
    cticks = np.array([r.quality.contact_ticks for r in rs], dtype=float)
    pos_rms = np.stack([r.quality.position_rms for r in rs])
    f_rms = np.stack([r.quality.force_sum_rms for r in rs])

    def pooled(rms: np.ndarray, w: np.ndarray) -> dict[str, float]:
        return _named(np.sqrt((rms**2 * w[:, None]).sum(0) / max(w.sum(), 1.0)))

    def peak(arrays: list[np.ndarray]) -> dict[str, float]:
        return _named(np.max(arrays, axis=0))

    def mean(arrays: list[np.ndarray | None]) -> dict[str, float]:
        return _named(np.mean([a for a in arrays if a is not None] or [np.zeros(5)], axis=0))

    return {
        "task": task,
        "condition": condition,
        "episodes": len(rs),
        "success_rate": float(np.mean([r.success for r in rs])),
        "phase_rates": {p: float(np.mean([r.phases[p] is not None for r in rs])) for p in PHASES},
        "outcomes": {o: sum(r.outcome == o for r in rs) for o in sorted({r.outcome for r in rs})},
        "faults": [r.fault for r in rs if r.fault],
        "failed_seeds": [r.seed for r in rs if not r.success],
        "position_error_rms": pooled(pos_rms, ticks),
        "position_error_max": peak([r.quality.position_max for r in rs]),
        "force_sum_rms_contact": pooled(f_rms, cticks),
        "grasp_peak_follower": peak([r.quality.grasp_peak_follower for r in rs]),
        "grasp_peak_leader": peak([r.quality.grasp_peak_leader for r in rs]),
        "grasp_mean_follower": mean([r.quality.grasp_mean_follower for r in rs]),
        "grasp_mean_leader": mean([r.quality.grasp_mean_leader for r in rs]),
        "loop_speed_x_realtime": float(np.mean([r.loop.speed for r in rs])),
    }


def _named(values: np.ndarray) -> dict[str, float]:
    return {n: float(v) for n, v in zip(JOINT_NAMES, values, strict=True)}


def _row(label: str, named: dict[str, float], scale: tuple[float, float], fmt: str) -> str:
    values = [named[n] for n in JOINT_NAMES]
    cells = [format(v * (scale[1] if i == 4 else scale[0]), fmt) for i, v in enumerate(values)]
    return f"  {label:<24}" + "".join(f"{c:>9}" for c in cells)


def format_table(summaries: Sequence[dict[str, Any]]) -> str:
    """Human-readable summary: rates per pair, then the quality figures per joint."""
    lines = [
        f"{'task':<12}{'cond':<6}{'n':>4}{'success':>9}"
        + "".join(f"{p:>7}" for p in PHASES)
        + "  outcomes"
    ]
    for s in summaries:
        rates = "".join(f"{s['phase_rates'][p]:>7.0%}" for p in PHASES)
        lines.append(
            f"{s['task']:<12}{s['condition']:<6}{s['episodes']:>4}"
            f"{s['success_rate']:>9.0%}{rates}  {s['outcomes']}"
        )
    head = f"  {'(joint1..4 | gripper)':<24}" + "".join(f"{n:>9}" for n in JOINT_NAMES)
    for s in summaries:
        lines += [
            f"{s['task']} / {s['condition']}:",
            head,
            _row("|th_l-th_f| rms mrad|mm", s["position_error_rms"], (1e3, 1e3), ".3f"),
            _row("|th_l-th_f| max mrad|mm", s["position_error_max"], (1e3, 1e3), ".3f"),
            _row("tau_l+tau_f rms mNm|mN", s["force_sum_rms_contact"], (1e3, 1e3), ".1f"),
            _row("grasp peak |tau_f| Nm|N", s["grasp_peak_follower"], (1, 1), ".3f"),
            _row("grasp peak |tau_l| Nm|N", s["grasp_peak_leader"], (1, 1), ".3f"),
            _row("held mean tau_f Nm|N", s["grasp_mean_follower"], (1, 1), ".3f"),
            _row("held mean tau_l Nm|N", s["grasp_mean_leader"], (1, 1), ".3f"),
        ]
    return "\n".join(lines)


def teleop(
    jobs: Sequence[tuple[str, str, int]],
    clock: str,
    workers: int,
    as_json: bool,
    counts: int | None = None,
) -> int:
    """Run, print, and return 0 when every pair reached :data:`SUCCESS_TARGET`."""
    summaries = summarise(run_jobs(jobs, clock, workers, counts))
    if as_json:
        print(json.dumps({"pairs": summaries}, indent=2))
    else:
        print(format_table(summaries))
    return 0 if all(s["success_rate"] >= SUCCESS_TARGET for s in summaries) else 1


def bench(seconds: float, clock: str, as_json: bool, spin_margin: float = 0.001) -> int:
    """Continuous teleoperation for ``seconds``; print the loop figures."""
    load_before = os.getloadavg()[0]
    stats, fault = bench_loop(seconds, clock, spin_margin=spin_margin)
    figures = {
        **stats.as_dict(),
        "clock": clock,
        "spin_margin_ms": spin_margin * 1e3,
        "fault": fault,
        "load_average_1min_before": load_before,
        "load_average_1min_after": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }
    if as_json:
        print(json.dumps(figures, indent=2))
    else:
        for key, value in figures.items():
            print(f"{key:<20} {value:.4g}" if isinstance(value, float) else f"{key:<20} {value}")
    return 0 if fault is None else 1
