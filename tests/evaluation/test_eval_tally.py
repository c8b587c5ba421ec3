"""The tally: Wilson intervals on known counts, and per-phase counts of judge-scored trials."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bivla.messages import Event, EventKind, Outcome
from services.evaluation.tally import Rate, tally, tally_by_condition, wilson
from services.evaluation.trials.recorder import episode_summary
from services.evaluation.trials.results import TrialResult
from services.simulator.judge import Judge, SimState
from services.simulator.layout import BALL_RADIUS

# Wilson 95 % score intervals (z = 1.96), from the closed form, to 4 decimals.
KNOWN = {
    (0, 10): (0.0, 0.2775),
    (2, 10): (0.0567, 0.5098),
    (5, 10): (0.2366, 0.7634),
    (8, 10): (0.4902, 0.9433),
    (10, 10): (0.7225, 1.0),
    (1, 2): (0.0945, 0.9055),
    (0, 4): (0.0, 0.4899),
    (19, 20): (0.7639, 0.9911),
}


@pytest.mark.parametrize(("counts", "expected"), KNOWN.items())
def test_wilson_matches_known_intervals(counts, expected) -> None:
    lo, hi = wilson(*counts)
    assert (round(lo, 4), round(hi, 4)) == expected


@pytest.mark.parametrize("n", [1, 3, 10, 37])
def test_wilson_endpoints_solve_the_score_equation(n: int) -> None:
    z = 1.959963984540054
    for count in range(n + 1):
        p_hat = count / n
        for p in wilson(count, n):
            if 1e-9 < p < 1.0 - 1e-9:  # the clamped ends of count = 0 or n
                assert abs(p_hat - p) == pytest.approx(z * math.sqrt(p * (1 - p) / n), abs=1e-9)


def test_wilson_edge_cases() -> None:
    assert wilson(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="count"):
        wilson(11, 10)
    rate = Rate(8, 10)
    assert rate.percent() == 80
    assert rate.to_json() == {"rate": 0.8, "ci95": [0.4902, 0.9433], "count": 8}


# -- judge-driven: scripted ball states through the real judge, scored like the robot's events --
START, TARGET, DT = (0.22, 0.0), (0.14, 0.12), 0.01


def _states(t0: float, seconds: float, xy, z: float, held=False, support=False) -> list:
    return [
        SimState(round(t0 + i * DT, 6), np.array([*xy, z]), np.zeros(3), held, held, support)
        for i in range(round(seconds / DT))
    ]


SCRIPTS = {
    "success": lambda: (
        _states(0.0, 0.5, START, BALL_RADIUS, support=True)
        + _states(0.5, 0.5, START, 0.08, held=True)
        + _states(1.0, 0.5, TARGET, 0.08, held=True)
        + _states(1.5, 1.0, TARGET, BALL_RADIUS, support=True)
    ),
    "dropped after pick": lambda: (
        _states(0.0, 0.5, START, 0.08, held=True)
        + _states(0.5, 1.0, (0.30, -0.10), BALL_RADIUS, support=True)
    ),
    "dropped after move": lambda: (
        _states(0.0, 0.5, START, 0.08, held=True)
        + _states(0.5, 0.5, TARGET, 0.08, held=True)
        + _states(1.0, 1.0, (0.30, -0.10), BALL_RADIUS, support=True)
    ),
    "timeout": lambda: _states(0.0, 3.1, START, BALL_RADIUS, support=True),
}


def judged(condition: str, seed: int, script: str, start: float = 100.0) -> TrialResult:
    """Run ``script`` through a Judge (3 s limit) and score it from robot-style events, as an
    evaluation trial is scored (episode times are sim times minus the start)."""
    judge = Judge(TARGET, START, time_limit=3.0)

    def robot_event(t: float, kind: EventKind, **fields) -> Event:
        return Event(time=start + t, wall_time=0.0, robot="omx0", kind=kind, episode="e", **fields)

    events = [robot_event(0.0, EventKind.EPISODE_STARTED)]
    for state in SCRIPTS[script]():
        for event in judge.update(state):
            if event.is_outcome:
                events.append(
                    robot_event(
                        event.time,
                        EventKind.EPISODE_ENDED,
                        outcome=event.kind,
                        detail={"duration": event.time},
                    )
                )
            else:
                events.append(robot_event(event.time, EventKind.PHASE, phase=event.kind))
        if judge.outcome is not None:
            break
    summary = episode_summary(events, "e")
    return TrialResult(
        condition,
        seed,
        "put ball upward",
        summary["outcome"],
        summary["phases"],
        summary["duration_s"],
        0.0,
    )


def test_scripted_outcomes_score_as_the_judge_says() -> None:
    success = judged("up", 0, "success")
    assert success.outcome == "success"
    assert list(success.phases) == ["pick", "move", "place"]
    assert success.phases["pick"] == pytest.approx(0.5)
    assert judged("up", 1, "dropped after pick").phases.keys() == {"pick"}
    assert judged("up", 2, "dropped after move").outcome == "dropped"
    timeout = judged("up", 3, "timeout")
    assert (timeout.outcome, timeout.phases, timeout.duration_s) == ("timeout", {}, 3.0)


def test_tally_counts_phases_and_successes_per_condition() -> None:
    trials = [
        judged("up", 0, "success"),
        judged("up", 1, "success"),
        judged("up", 2, "dropped after move"),
        judged("up", 3, "timeout"),
        judged("down", 0, "dropped after pick"),
        judged("down", 1, "success"),
    ]
    groups = tally_by_condition(trials, ["up", "down"])
    up, down = groups["up"], groups["down"]
    assert up.n == 4 and down.n == 2
    assert {c: r.count for c, r in up.rates.items()} == {
        "pick": 3,
        "move": 3,
        "place": 2,
        "overall": 2,
    }
    assert {c: r.count for c, r in down.rates.items()} == {
        "pick": 2,
        "move": 1,
        "place": 1,
        "overall": 1,
    }
    assert up.outcomes == {"success": 2, "dropped": 1, "timeout": 1}
    everything = tally(trials)
    assert everything.n == 6 and everything.rates["overall"].count == 3
    assert everything.to_json()["overall"] == {"rate": 0.5, "ci95": [0.1876, 0.8124], "count": 3}


def test_an_empty_condition_is_reported_with_zero_trials() -> None:
    groups = tally_by_condition([judged("up", 0, "success")], ["up", "down"])
    assert groups["down"].n == 0
    assert groups["down"].to_json()["pick"] == {"rate": 0.0, "ci95": [0.0, 1.0], "count": 0}


def test_the_tally_agrees_with_bivla_run() -> None:
    from services.controller.clients.run import summary

    trials = [judged("up", i, s) for i, s in enumerate(SCRIPTS)]
    counted = tally(trials)
    assert summary(trials) == {c: r.rate for c, r in counted.rates.items()}


def test_a_fault_without_a_fault_event_keeps_the_episode_ends_reason() -> None:
    """A hold past hold_timeout_s ends the episode as fault with no FAULT event: its reason
    is the trial's fault."""

    def event(kind: EventKind, **fields) -> Event:
        return Event(time=1.0, wall_time=0.0, robot="omx0", kind=kind, episode="e", **fields)

    why = "the follower held for more than 5 s (hold_timeout_s): the policy request failed"
    ended = event(EventKind.EPISODE_ENDED, outcome=Outcome.FAULT, reason=why,
                  detail={"duration": 6.0})  # fmt: skip
    summary = episode_summary([event(EventKind.EPISODE_STARTED), ended], "e")
    assert (summary["outcome"], summary["fault"]) == ("fault", why)
    faulted = event(EventKind.FAULT, reason="joint2 out of range")
    summary = episode_summary([event(EventKind.EPISODE_STARTED), faulted, ended], "e")
    assert summary["fault"] == "joint2 out of range"  # the FAULT event's own reason wins
