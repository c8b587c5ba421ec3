"""The first ball lifted (pure logic on a stand-in for the workcell's balls; the real scene is in
tests/evaluation/trials/test_eval_trial.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from services.simulator.layout import BALL_RADIUS
from services.simulator.lifts import FirstLift


class Balls:
    def __init__(self) -> None:
        self.z = {"ball": BALL_RADIUS, "distractor1": BALL_RADIUS}

    def ball_names(self) -> tuple[str, ...]:
        return tuple(self.z)

    def ball(self, name: str = "ball") -> SimpleNamespace:
        return SimpleNamespace(pos=np.array([0.1, 0.0, self.z[name]]))


def test_the_first_lift_is_kept() -> None:
    balls = Balls()
    lift = FirstLift(balls)
    lift.update()
    assert lift.name is None  # every ball at rest on the table
    balls.z["distractor1"] = BALL_RADIUS + 0.009  # not yet clear of the table
    lift.update()
    assert lift.name is None
    balls.z["distractor1"] = BALL_RADIUS + 0.02
    lift.update()
    assert lift.name == "distractor1"
    balls.z["ball"] = BALL_RADIUS + 0.05  # lifted later: the first stays
    lift.update()
    assert lift.name == "distractor1"
