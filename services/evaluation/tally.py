"""Per-phase success counts of evaluation trials, with Wilson 95 % confidence intervals.

A trial *reached* a phase when the judge reported it (``phases`` holds its time); it
*succeeded* (``overall``) only when its outcome is ``success`` (all three phases, no drop,
within the time limit). Rates are shares of the trials of a condition (or of all trials).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, Protocol

PHASES: Final = ("pick", "move", "place")
COLUMNS: Final = (*PHASES, "overall")
"""The paper's columns: Pick, Move, Place, Overall."""
Z95: Final = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""


class Scored(Protocol):
    """What the tally reads of a trial."""

    @property
    def condition(self) -> str: ...
    @property
    def outcome(self) -> str: ...
    @property
    def phases(self) -> Mapping[str, float]: ...


def wilson(count: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``count / n`` (fractions, 0..1).

    ``n = 0`` gives the uninformative ``(0.0, 1.0)``.

    Raises:
        ValueError: ``count`` outside ``0..n``.
    """
    if not 0 <= count <= n:
        raise ValueError(f"count must be in 0..{n}, got {count}")
    if n == 0:
        return 0.0, 1.0
    p = count / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Rate:
    """``count`` of ``n`` trials; ``rate`` and ``ci95`` are fractions (0..1)."""

    count: int
    n: int

    @property
    def rate(self) -> float:
        return self.count / self.n if self.n else 0.0

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson(self.count, self.n)

    def percent(self) -> int:
        """The rate in whole percent, as the paper prints it."""
        return round(100 * self.rate)

    def to_json(self) -> dict[str, Any]:
        lo, hi = self.ci95
        return {
            "rate": round(self.rate, 4),
            "ci95": [round(lo, 4), round(hi, 4)],
            "count": self.count,
        }


@dataclass(frozen=True)
class Tally:
    """Counts of one group of trials: ``n``, one :class:`Rate` per column, outcome counts."""

    n: int
    rates: dict[str, Rate]
    outcomes: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        return {
            "n": self.n,
            **{column: self.rates[column].to_json() for column in COLUMNS},
            "outcomes": dict(sorted(self.outcomes.items())),
        }


def tally(trials: Iterable[Scored]) -> Tally:
    """Count phases reached and successes over ``trials``."""
    group = list(trials)
    n = len(group)
    rates = {phase: Rate(sum(phase in t.phases for t in group), n) for phase in PHASES}
    rates["overall"] = Rate(sum(t.outcome == "success" for t in group), n)
    outcomes: dict[str, int] = {}
    for trial in group:
        outcomes[trial.outcome] = outcomes.get(trial.outcome, 0) + 1
    return Tally(n, rates, outcomes)


def tally_by_condition(trials: Iterable[Scored], conditions: Sequence[str]) -> dict[str, Tally]:
    """One :class:`Tally` per condition, in ``conditions`` order (empty ones included)."""
    group = list(trials)
    return {c: tally(t for t in group if t.condition == c) for c in conditions}
