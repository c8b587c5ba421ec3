"""Demonstration collection, the pure part of ``bivla collect``: which trials to run, driving a
robot through reset -> scripted-operator teleop episode -> outcome, keeping only successes.

The robot is reached through :class:`RobotClient` (the Zenoh adapter implements it over
``bivla/{robot}/control/*`` and ``bivla/{robot}/events``; tests use a fake). The demos
themselves are written by a :class:`~services.recorder.recording.recorder.Recorder` with
``only_success=True`` into the collector's own ``--out`` folder, so that dataset holds exactly
the kept demonstrations, while the recorder service's dataset keeps every episode.

Budgets of the paper: 3 Up + 3 Down per task (``per_condition=3``); for Mix, one per
condition of both tasks (``tasks=("two-target", "two-source"), per_condition=1``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from services.recorder.errors import RecorderError

CONDITIONS = ("up", "down")
SEED_STRIDE = 1000
"""Seeds of attempt ``a`` of slot ``s``: ``seed + s * SEED_STRIDE + a`` (distinct, reproducible)."""


class CollectError(RecorderError):
    """The robot refused a request, or a slot ran out of attempts."""


class CollectionIncomplete(CollectError):
    """A slot ran out of attempts; ``report`` holds what was collected so far."""

    def __init__(self, message: str, report: CollectionReport) -> None:
        super().__init__(message)
        self.report = report


class RobotClient(Protocol):
    def reset(self, task: str, condition: str, seed: int) -> None:
        """Load the scene; raises CollectError when refused."""

    def start_teleop(self) -> str:
        """Start a scripted-operator episode; returns its episode id."""

    def wait_outcome(self, episode_id: str, timeout: float) -> str | None:
        """The episode's outcome (``success``, ``dropped``, ...); ``None`` on timeout."""


@dataclass(frozen=True)
class Trial:
    """One attempt: scene and the episode it produced, with its outcome."""

    task: str
    condition: str
    seed: int
    episode_id: str = ""
    outcome: str | None = None


@dataclass(frozen=True)
class Slot:
    """``count`` successful demos wanted for ``task`` under ``condition``."""

    task: str
    condition: str
    count: int


def plan(tasks: Sequence[str], per_condition: int, conditions=CONDITIONS) -> list[Slot]:
    """The slots to fill: every task x condition, ``per_condition`` demos each."""
    if per_condition < 1:
        raise CollectError(f"--per-condition must be >= 1, got {per_condition}")
    if not tasks:
        raise CollectError("no task given")
    return [Slot(task, condition, per_condition) for task in tasks for condition in conditions]


@dataclass
class CollectionReport:
    kept: list[Trial] = field(default_factory=list)
    discarded: list[Trial] = field(default_factory=list)

    def summary(self) -> str:
        kept = Counter(f"{t.task}/{t.condition}" for t in self.kept)
        why = Counter(str(t.outcome or "no outcome") for t in self.discarded)
        parts = ", ".join(f"{n} {k}" for k, n in sorted(kept.items()))
        reasons = ", ".join(f"{n} {k}" for k, n in sorted(why.items()))
        text = f"kept {len(self.kept)} successful demonstrations ({parts})"
        return text + f"; discarded {len(self.discarded)}" + (f" ({reasons})" if reasons else "")


def run_trial(client: RobotClient, trial: Trial, timeout: float) -> Trial:
    client.reset(trial.task, trial.condition, trial.seed)
    episode_id = client.start_teleop()
    outcome = client.wait_outcome(episode_id, timeout)
    return Trial(trial.task, trial.condition, trial.seed, episode_id, outcome)


def collect(
    client: RobotClient,
    slots: Sequence[Slot],
    seed: int = 0,
    max_attempts_factor: int = 4,
    timeout: float = 120.0,
    on_trial: Callable[[Trial, CollectionReport], None] | None = None,
) -> CollectionReport:
    """Fill every slot with successful demonstrations.

    Args:
        max_attempts_factor: a slot of ``n`` demos gets at most ``n * factor`` attempts.
        timeout: wall time to wait for one episode's outcome, s.
        on_trial: called after every attempt (progress bars).

    Raises:
        CollectError: the robot refused a request.
        CollectionIncomplete: a slot ran out of attempts (the report so far is in
            ``exc.report``).
    """
    report = CollectionReport()
    for number, slot in enumerate(slots):
        _fill(
            client,
            slot,
            seed + number * SEED_STRIDE,
            max_attempts_factor,
            timeout,
            report,
            on_trial,
        )
    return report


def _fill(
    client,
    slot: Slot,
    first_seed: int,
    factor: int,
    timeout: float,
    report: CollectionReport,
    on_trial,
) -> None:
    """Run attempts of one slot until it has ``slot.count`` successes (seeds count up)."""
    kept = attempt = 0
    while kept < slot.count:
        if attempt >= slot.count * factor:
            raise CollectionIncomplete(
                f"only {kept} of {slot.count} {slot.condition} demonstrations of "
                f"{slot.task} succeeded in {attempt} attempts; {report.summary()}",
                report,
            )
        trial = run_trial(client, Trial(slot.task, slot.condition, first_seed + attempt), timeout)
        attempt += 1
        if trial.outcome == "success":
            kept += 1
            report.kept.append(trial)
        else:
            report.discarded.append(trial)
        if on_trial is not None:
            on_trial(trial, report)
