"""cProfile of 3 Two-Target trials of the shipped checkpoint at batch 1 (the default runtime,
one warm-up trial first), in this process: the functions by own time, then by cumulative time.
Under the profiler the Python of the 1 kHz tick costs more than it does without it, so read its
shares as an upper bound.

Run from the repository root: .venv/bin/python results/2026-12-25-eval-cpu/profile_trials.py
"""

from services.simulator import gl

gl.configure()  # before mujoco is imported

import cProfile  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from services.evaluation.evaluate import EvalConfig, plan_trials  # noqa: E402
from services.evaluation.trials.trial import TrialRunner  # noqa: E402

CHECKPOINT = Path("checkpoints/bi-vla-default")


def main() -> None:
    config = EvalConfig(CHECKPOINT, "two-target", Path("unused"), trials=2, seed=400, videos=0)
    specs, _ = plan_trials(config)
    runner = TrialRunner(CHECKPOINT, "two-target", runtime="auto")
    runner.run(specs[0])  # warm-up: the model compiled, the scene built
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    for spec in specs[1:4]:
        result = runner.run(spec)
        print(result.outcome, result.duration_s)
    profile.disable()
    print("wall", time.perf_counter() - start)
    stats = pstats.Stats(profile)
    stats.sort_stats("tottime").print_stats(35)
    stats.sort_stats("cumulative").print_stats(45)


if __name__ == "__main__":
    main()
