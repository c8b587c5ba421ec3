"""The scripted follower demo does every task by a real friction grasp."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.simulator.errors import SceneError
from services.simulator.judge import Outcome, Phase
from services.simulator.planner import Variation, plan_pick_place
from services.simulator.scripted import run_trial
from services.simulator.tasks import HOME, TASKS, make_task
from services.simulator.workcell import Workcell

PAIRS = [(task, condition) for task in sorted(TASKS) for condition in ("up", "down")]


@pytest.mark.parametrize(("task", "condition"), PAIRS)
def test_scripted_demo_succeeds(task: str, condition: str) -> None:
    result = run_trial(task, condition, seed=11)
    assert result.outcome is Outcome.SUCCESS, result.events
    times = result.phases
    assert times[Phase.PICK] < times[Phase.MOVE] < times[Phase.PLACE]
    assert times[Phase.PLACE] < make_task(task).time_limit


@pytest.mark.slow
@pytest.mark.parametrize(("task", "condition"), PAIRS)
def test_scripted_demo_succeeds_over_seeds_with_human_variation(task: str, condition: str) -> None:
    outcomes = [
        run_trial(task, condition, seed, variation=Variation.human(seed)).outcome
        for seed in range(3)
    ]
    assert outcomes == [Outcome.SUCCESS] * 3


def test_ball_is_held_by_friction_not_welded() -> None:
    """With slippery finger pads the same plan cannot lift the ball."""
    cell = make_task("two-target").build_workcell()
    model = cell.model
    assert not any(model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD for i in range(model.neq))
    for geom in ("follower/pad_left", "follower/pad_right", "ball"):
        model.geom(geom).friction[0] = 0.02
    result = run_trial("two-target", "up", seed=0, workcell=cell)
    assert result.outcome is not Outcome.SUCCESS
    assert result.phases[Phase.MOVE] is None


def test_ball_follows_the_gripper_while_carried() -> None:
    heights: list[tuple[float, float]] = []

    def record(cell: Workcell) -> None:
        if cell.sim_state().held:
            heights.append((cell.ball().pos[2], cell.follower.tcp_position()[2]))

    result = run_trial("two-source", "up", seed=0, on_tick=record)
    assert result.outcome is Outcome.SUCCESS
    ball_z, tcp_z = np.array(heights).T
    assert ball_z.max() > 0.08
    np.testing.assert_allclose(ball_z, tcp_z, atol=0.01)


def test_plan_samples_are_smooth_and_end_at_start() -> None:
    plan = plan_pick_place(HOME, (0.22, 0.0), (0.14, 0.12), Variation.human(3))
    times = np.arange(0.0, plan.duration + 0.5, 0.001)
    angles = np.array([plan.sample(t)[0] for t in times])
    velocities = np.array([plan.sample(t)[1] for t in times])
    np.testing.assert_allclose(angles[0], HOME)
    np.testing.assert_allclose(angles[-1], HOME)
    np.testing.assert_allclose(np.diff(angles, axis=0) / 0.001, velocities[1:], atol=0.02)
    assert np.max(np.abs(velocities[:, :4])) < 2.0
    assert plan.label(0.0) == "approach"
    assert plan.label(plan.duration + 1.0) == "done"


def test_trial_refuses_a_workcell_of_another_task() -> None:
    with pytest.raises(SceneError, match="two-source"):
        run_trial("two-source", "up", seed=0, workcell=make_task("two-target").build_workcell())
