"""Judge unit tests on hand-placed ball states (no physics)."""

from __future__ import annotations

import numpy as np

from services.simulator.judge import REST_TIME, Judge, Outcome, Phase, SimState
from services.simulator.layout import BALL_RADIUS

START = (0.22, 0.0)
TARGET = (0.14, 0.12)
DT = 0.01


def state(
    t: float,
    xy: tuple[float, float],
    z: float,
    *,
    held: bool = False,
    support: bool = False,
    speed: float = 0.0,
) -> SimState:
    return SimState(t, np.array([*xy, z]), np.array([speed, 0.0, 0.0]), held, held, support)


def feed(judge: Judge, states: list[SimState]) -> list[tuple[float, Phase | Outcome]]:
    return [(e.time, e.kind) for s in states for e in judge.update(s)]


def hold(
    t0: float, seconds: float, xy: tuple[float, float], z: float, **kw: bool
) -> list[SimState]:
    n = round(seconds / DT)
    return [state(round(t0 + i * DT, 6), xy, z, **kw) for i in range(n)]


def new_judge(limit: float = 20.0) -> Judge:
    return Judge(target_xy=TARGET, start_xy=START, time_limit=limit)


def test_full_pick_move_place_is_success_with_sim_timestamps() -> None:
    judge = new_judge()
    states = (
        hold(0.0, 0.5, START, BALL_RADIUS, support=True)
        + hold(0.5, 0.2, START, BALL_RADIUS, held=True, support=True)  # grasped, on table
        + hold(0.7, 0.5, START, 0.08, held=True)  # lifted
        + hold(1.2, 0.5, TARGET, 0.08, held=True)  # carried over target
        + hold(1.7, 1.0, TARGET, BALL_RADIUS, support=True)
    )  # released, resting
    events = feed(judge, states)
    assert [kind for _, kind in events] == [Phase.PICK, Phase.MOVE, Phase.PLACE, Outcome.SUCCESS]
    assert events[0][0] == 0.7
    assert events[1][0] == 1.2
    assert events[2][0] == round(1.7 + REST_TIME, 6)
    assert judge.outcome is Outcome.SUCCESS
    assert judge.update(state(5.0, START, BALL_RADIUS)) == []


def test_held_on_the_table_is_not_a_pick() -> None:
    judge = new_judge()
    events = feed(judge, hold(0.0, 1.0, START, BALL_RADIUS + 0.005, held=True, support=True))
    assert events == []


def test_lifted_but_touching_one_finger_is_not_a_pick() -> None:
    judge = new_judge()
    one_finger = [
        SimState(0.01 * i, np.array([*START, 0.08]), np.zeros(3), True, False, False)
        for i in range(50)
    ]
    assert feed(judge, one_finger) == []


def test_carried_elsewhere_is_pick_without_move() -> None:
    judge = new_judge()
    events = feed(judge, hold(0.0, 1.0, (0.3, -0.1), 0.08, held=True))
    assert [kind for _, kind in events] == [Phase.PICK]
    assert judge.phases == [Phase.PICK]


def test_dropped_outside_target_after_pick() -> None:
    judge = new_judge()
    states = (
        hold(0.0, 0.3, START, 0.08, held=True)
        + hold(0.3, 0.2, (0.18, 0.05), 0.05, speed=0.5)  # falling
        + hold(0.5, 1.0, (0.18, 0.05), BALL_RADIUS, support=True)
    )
    events = feed(judge, states)
    assert [kind for _, kind in events] == [Phase.PICK, Outcome.DROPPED]
    assert events[-1][0] == round(0.5 + REST_TIME, 6)


def test_released_over_target_but_rolled_out_is_dropped() -> None:
    judge = new_judge()
    outside = (TARGET[0] + 0.06, TARGET[1])
    states = (
        hold(0.0, 0.3, START, 0.08, held=True)
        + hold(0.3, 0.3, TARGET, 0.08, held=True)
        + hold(0.6, 1.0, outside, BALL_RADIUS, support=True)
    )
    events = feed(judge, states)
    assert [kind for _, kind in events] == [Phase.PICK, Phase.MOVE, Outcome.DROPPED]


def test_ball_knocked_off_its_source_is_dropped() -> None:
    judge = new_judge()
    events = feed(judge, hold(0.0, 1.0, (START[0] + 0.05, START[1]), BALL_RADIUS, support=True))
    assert [kind for _, kind in events] == [Outcome.DROPPED]


def test_ball_falling_off_the_table_is_dropped_at_once() -> None:
    judge = new_judge()
    events = feed(judge, [state(0.1, (0.5, 0.5), -0.2, speed=2.0)])
    assert events == [(0.1, Outcome.DROPPED)]


def test_untouched_ball_times_out_at_the_limit() -> None:
    judge = new_judge(limit=2.0)
    events = feed(judge, hold(0.0, 3.0, START, BALL_RADIUS, support=True))
    assert events == [(2.0, Outcome.TIMEOUT)]


def test_ball_pushed_into_target_without_pick_is_not_success() -> None:
    judge = new_judge(limit=2.0)
    events = feed(judge, hold(0.0, 3.0, TARGET, BALL_RADIUS, support=True))
    assert [kind for _, kind in events] == [Outcome.TIMEOUT]


def test_held_still_over_target_is_not_placed() -> None:
    judge = new_judge(limit=3.0)
    states = hold(0.0, 0.3, START, 0.08, held=True) + hold(0.3, 3.0, TARGET, 0.04, held=True)
    events = feed(judge, states)
    assert [kind for _, kind in events] == [Phase.PICK, Phase.MOVE, Outcome.TIMEOUT]
