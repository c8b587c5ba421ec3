"""The paper's reference numbers (Bi-VLA, Tables II-IV) as data: success rates in percent.

Each task maps a method to its per-condition phase rates ``{"pick", "move", "place",
"overall"}`` and its overall rate (the underlined number: the mean over Up and Down). Every
case of the paper ran n = 10 trials per condition.
"""

from __future__ import annotations

from typing import Final

PAPER_TRIALS: Final = 10
"""Trials per condition in the paper."""

PhaseRates = dict[str, int]


def _rates(pick: int, move: int, place: int, overall: int) -> PhaseRates:
    return {"pick": pick, "move": move, "place": place, "overall": overall}


PAPER: Final[dict[str, dict[str, dict[str, PhaseRates | int]]]] = {
    "two-target": {
        "Bi-ACT": {"up": _rates(100, 100, 100, 100), "down": _rates(0, 0, 0, 0), "overall": 50},
        "Bi-VLA (DistilBERT)": {
            "up": _rates(100, 100, 100, 100),
            "down": _rates(100, 100, 20, 20),
            "overall": 60,
        },
        "Bi-VLA (SigLIP)": {
            "up": _rates(80, 80, 80, 80),
            "down": _rates(100, 100, 100, 100),
            "overall": 90,
        },
        "Bi-VLA (SigLIP-Mix)": {
            "up": _rates(70, 70, 70, 70),
            "down": _rates(70, 70, 70, 70),
            "overall": 70,
        },
    },
    "two-source": {
        "Bi-ACT": {
            "up": _rates(90, 90, 90, 90),
            "down": _rates(100, 100, 100, 100),
            "overall": 95,
        },
        "Bi-VLA (SigLIP)": {
            "up": _rates(100, 100, 100, 100),
            "down": _rates(80, 80, 80, 80),
            "overall": 90,
        },
        "Bi-VLA (SigLIP-Mix)": {
            "up": _rates(100, 100, 100, 100),
            "down": _rates(80, 80, 80, 80),
            "overall": 90,
        },
    },
    "three-ball": {
        "Bi-ACT": {"up": _rates(100, 100, 100, 100), "down": _rates(0, 0, 0, 0), "overall": 50},
        "Bi-VLA (SigLIP)": {
            "up": _rates(100, 100, 100, 100),
            "down": _rates(50, 50, 50, 50),
            "overall": 75,
        },
        "Bi-VLA (SigLIP-Mix)": {
            "up": _rates(90, 90, 90, 90),
            "down": _rates(70, 60, 60, 60),
            "overall": 75,
        },
    },
}
"""task -> paper method -> ``{"up": PhaseRates, "down": PhaseRates, "overall": int}``."""

TITLES: Final[dict[str, str]] = {
    "two-target": "Two-Target (language-disambiguable)",
    "two-source": "Two-Source (vision-disambiguable)",
    "three-ball": "Two-Source, unlearned 3-ball environment",
}
"""Table titles, as the paper's captions."""

CONDITION_COLUMN: Final[dict[str, str]] = {
    "two-target": "Target",
    "two-source": "Source",
    "three-ball": "Source",
}
"""What the condition column is called in each table (the condition picks a target or a
source)."""


def paper_overall(task: str, method: str) -> int | None:
    """The paper's overall success rate (%) of ``method`` on ``task``; ``None`` if not run."""
    row = PAPER.get(task, {}).get(method)
    return None if row is None else int(row["overall"])  # type: ignore[arg-type]


def paper_phases(task: str, method: str, condition: str) -> PhaseRates | None:
    """The paper's phase rates (%) of ``method`` on ``task`` under ``condition``."""
    row = PAPER.get(task, {}).get(method)
    return None if row is None else row.get(condition)  # type: ignore[return-value]
