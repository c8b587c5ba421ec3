"""Issue 29, item 3: which of Three-ball's two distractors breaks the Two-Source Bi-VLA's Down
trials. Runs `bivla eval`'s own code in this process (--workers 0) on scenes that differ from
Three-ball by one ball: `no-beyond` drops the ball beyond the target (distractor2),
`no-other-source` drops the ball on the other source (distractor1); `three-ball` is the control;
`beyond-at:X,Y` is `no-other-source` with distractor2 at (X, Y) m instead.
The scene variants are registered here only, not in the project.

Usage: python ablate.py CKPT VARIANT CONDITION TRIALS SEED OUT.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from services.simulator import gl

gl.configure()  # before anything imports mujoco

from services.evaluation.evaluate import EvalConfig, evaluate  # noqa: E402
from services.simulator import tasks  # noqa: E402
from services.simulator.layout import DISTRACTOR_SPOT_XY, THREE_BALL, TWO_SOURCE, Layout  # noqa: E402


class NoBeyond(tasks.ThreeBall):
    name = "no-beyond"
    layout = Layout("no-beyond", TWO_SOURCE.spots, balls=("ball", "distractor1"))

    def distractors(self, condition: str) -> tuple[tuple[float, float], ...]:
        return super().distractors(condition)[:1]


class NoOtherSource(tasks.ThreeBall):
    name = "no-other-source"
    layout = Layout("no-other-source", TWO_SOURCE.spots, balls=("ball", "distractor2"))

    def distractors(self, condition: str) -> tuple[tuple[float, float], ...]:
        return (DISTRACTOR_SPOT_XY,)


def moved(name: str, xy: tuple[float, float]) -> type[tasks.ThreeBall]:
    """``no-other-source`` with distractor2 at ``xy`` (m), called ``name``."""

    def distractors(self: tasks.ThreeBall, condition: str) -> tuple[tuple[float, float], ...]:
        return (xy,)

    return type("BeyondAt", (NoOtherSource,), {"name": name, "distractors": distractors})


tasks.TASKS.update({NoBeyond.name: NoBeyond, NoOtherSource.name: NoOtherSource})
if THREE_BALL.balls != ("ball", "distractor1", "distractor2"):
    raise SystemExit(f"Three-ball's balls changed ({THREE_BALL.balls}): revisit the variants")


def main() -> None:
    ckpt, variant, condition, trials, seed, out = sys.argv[1:]
    if variant.startswith("beyond-at:"):
        x, y = variant.removeprefix("beyond-at:").split(",")
        tasks.TASKS[variant] = moved(variant, (float(x), float(y)))
    task_cls = tasks.TASKS[variant]
    task_cls.conditions = (condition,)
    config = EvalConfig(
        policy=Path(ckpt),
        task=variant,
        out=Path(out).with_suffix(""),
        trials=int(trials),
        seed=int(seed),
        workers=0,
        videos=2,
        batch=10,
    )
    report = evaluate(config, say=lambda line: print(line, flush=True))
    Path(out).write_text(json.dumps(report, indent=1))
    c = report["per_condition"][condition]
    print(variant, condition, c["overall"], c["outcomes"])


if __name__ == "__main__":
    main()
