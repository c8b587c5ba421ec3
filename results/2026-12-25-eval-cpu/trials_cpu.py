"""Wall and CPU time of Two-Target trials of the shipped checkpoint as one `bivla eval` worker
runs them (in this process, the default runtime), at batch 8 (8 trials side by side, one forward
pass per query time: `bivla eval`'s default) and batch 1 (one trial at a time), each twice,
interleaved. A batch of 8 gives each trial bit for bit what batch 1 gives
(docs/experiments/2026-12-18-bf16-default.md), so the two differ only in cost.

Run from the repository root: .venv/bin/python results/2026-12-25-eval-cpu/trials_cpu.py
[PER_CONDITION] (default 4 per condition, seeds 400-403; start-up included in both times).
"""

from services.simulator import gl

gl.configure()  # before mujoco is imported

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from services.evaluation.evaluate import EvalConfig, plan_trials  # noqa: E402
from services.evaluation.trials.pool import run_trials  # noqa: E402
from services.evaluation.trials.worker import Job  # noqa: E402

CHECKPOINT = Path("checkpoints/bi-vla-default")


def main(batch: int, per_condition: int) -> None:
    config = EvalConfig(
        CHECKPOINT, "two-target", Path("unused"), trials=per_condition, seed=400, videos=0
    )
    specs, _ = plan_trials(config)
    job = Job(str(CHECKPOINT), "two-target", [], runtime="auto", batch=batch)
    wall, cpu = time.perf_counter(), time.process_time()
    pool = run_trials(job, specs, 0, lambda result, worker: None)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    sim = sum(r.duration_s for r in pool.results)
    placed = sum(r.outcome == "success" for r in pool.results)
    print(f"batch {batch}: {len(pool.results)} trials ({placed} placed), {sim:.1f} s sim, "
          f"wall {wall:.2f} s, CPU {cpu:.2f} s, CPU per sim second {cpu / sim:.3f}")  # fmt: skip


if __name__ == "__main__":
    for _ in range(2):
        for size in (8, 1):
            main(size, int(sys.argv[1]) if len(sys.argv) > 1 else 4)
