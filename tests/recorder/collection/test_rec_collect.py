"""The pure part of ``bivla collect``: plans, retries, only successes kept."""

from __future__ import annotations

import pytest

from services.recorder.collection.collect import (
    CollectError,
    CollectionIncomplete,
    Slot,
    collect,
    plan,
)


class FakeRobot:
    """Fails the attempts whose seed is in ``failing``; records the calls."""

    def __init__(self, failing: set[int] = frozenset(), outcome: str | None = "dropped") -> None:
        self.failing = failing
        self.bad_outcome = outcome
        self.calls: list[tuple] = []
        self.scene: tuple[str, str, int] | None = None

    def reset(self, task: str, condition: str, seed: int) -> None:
        self.calls.append(("reset", task, condition, seed))
        self.scene = (task, condition, seed)

    def start_teleop(self) -> str:
        self.calls.append(("start",))
        return f"ep{len(self.calls)}"

    def wait_outcome(self, episode_id: str, timeout: float) -> str | None:
        return self.bad_outcome if self.scene[2] in self.failing else "success"


def test_the_papers_budgets() -> None:
    assert plan(["two_target"], 3) == [Slot("two_target", "up", 3), Slot("two_target", "down", 3)]
    mix = plan(["two_target", "two_source"], 1)
    assert [(s.task, s.condition, s.count) for s in mix] == [
        ("two_target", "up", 1),
        ("two_target", "down", 1),
        ("two_source", "up", 1),
        ("two_source", "down", 1),
    ]
    with pytest.raises(CollectError, match="per-condition"):
        plan(["two_target"], 0)


def test_failures_are_discarded_and_retried_with_new_seeds() -> None:
    robot = FakeRobot(failing={1, 1000})
    progress = []
    report = collect(
        robot, plan(["two_target"], 3), seed=0, on_trial=lambda t, r: progress.append(len(r.kept))
    )
    assert [(t.condition, t.seed) for t in report.kept] == [
        ("up", 0),
        ("up", 2),
        ("up", 3),
        ("down", 1001),
        ("down", 1002),
        ("down", 1003),
    ]
    assert [(t.seed, t.outcome) for t in report.discarded] == [(1, "dropped"), (1000, "dropped")]
    assert progress == [1, 1, 2, 3, 3, 4, 5, 6]
    assert report.summary() == (
        "kept 6 successful demonstrations (3 two_target/down, 3 two_target/up); "
        "discarded 2 (2 dropped)"
    )
    assert robot.calls[:2] == [("reset", "two_target", "up", 0), ("start",)]


def test_a_slot_that_never_succeeds_stops_with_the_report() -> None:
    robot = FakeRobot(failing=set(range(2000)), outcome=None)
    with pytest.raises(CollectionIncomplete, match="only 0 of 1 up demonstrations") as info:
        collect(robot, plan(["two_source"], 1), max_attempts_factor=3)
    assert len(info.value.report.discarded) == 3
    assert "3 no outcome" in info.value.report.summary()
