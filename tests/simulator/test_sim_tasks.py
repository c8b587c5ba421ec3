"""Task registry, instructions and seeded resets."""

from __future__ import annotations

import numpy as np
import pytest

from services.simulator.errors import UnknownConditionError, UnknownTaskError
from services.simulator.layout import BALL_RADIUS
from services.simulator.tasks import BALL_JITTER, HOME, POSE_JITTER, TASKS, make_task
from services.simulator.workcell import Workcell

INSTRUCTIONS = {
    ("two-target", "up"): "put ball upward",
    ("two-target", "down"): "put ball downward",
    ("two-source", "up"): "pick ball upward",
    ("two-source", "down"): "pick ball downward",
    ("three-ball", "up"): "pick ball upward",
    ("three-ball", "down"): "pick ball downward",
}


def test_registry_and_instructions() -> None:
    assert set(TASKS) == {"two-target", "two-source", "three-ball"}
    for (name, condition), text in INSTRUCTIONS.items():
        task = make_task(name)
        assert task.conditions == ("up", "down")
        assert task.instruction(condition) == text
        assert task.time_limit > 0


def test_unknown_task_and_condition_name_the_known_ones() -> None:
    with pytest.raises(UnknownTaskError, match="two-source"):
        make_task("four-ball")
    with pytest.raises(UnknownConditionError, match="'up'"):
        make_task("two-target").instruction("left")


def test_up_and_down_are_up_and_down_in_the_overhead_image() -> None:
    """Image up is world +y: the Up spot has y > 0."""
    two_target, two_source = make_task("two-target"), make_task("two-source")
    assert two_target.target("up").xy[1] > 0 > two_target.target("down").xy[1]
    assert two_source.source("up").xy[1] > 0 > two_source.source("down").xy[1]
    assert two_target.source("up") == two_target.source("down")
    assert two_source.target("up") == two_source.target("down")


def test_reset_is_seeded_and_randomised() -> None:
    task = make_task("two-source")
    cell = Workcell.for_layout(task.layout)
    first = task.reset(cell, "up", seed=5)
    again = task.reset(cell, "up", seed=5)
    other = task.reset(cell, "up", seed=6)
    assert first.source_xy == again.source_xy
    np.testing.assert_array_equal(first.start_angles, again.start_angles)
    assert first.source_xy != other.source_xy
    offset = np.subtract(first.source_xy, task.source("up").xy)
    assert 0 < np.linalg.norm(offset) <= BALL_JITTER
    assert 0 < np.max(np.abs(first.start_angles - HOME)) <= POSE_JITTER
    np.testing.assert_allclose(cell.ball().pos, [*other.source_xy, BALL_RADIUS])
    np.testing.assert_allclose(cell.follower.angles(), other.start_angles)
    np.testing.assert_allclose(cell.leader.angles(), other.start_angles)
    assert cell.time == 0.0


def test_two_target_start_is_identical_for_both_conditions() -> None:
    task = make_task("two-target")
    cell = Workcell.for_layout(task.layout)
    up, down = task.reset(cell, "up", seed=2), task.reset(cell, "down", seed=2)
    assert up.source_xy == down.source_xy
    assert up.target_xy != down.target_xy


def test_three_ball_puts_distractors_on_the_other_source_and_beyond() -> None:
    task = make_task("three-ball")
    cell = Workcell.for_layout(task.layout)
    episode = task.reset(cell, "down", seed=1)
    assert cell.ball_names() == ("ball", "distractor1", "distractor2")
    assert np.linalg.norm(cell.ball("ball").pos[:2] - episode.source_xy) < 1e-9
    other = np.asarray(task.source("up").xy)
    assert np.linalg.norm(cell.ball("distractor1").pos[:2] - other) <= BALL_JITTER
    assert episode.source_xy[1] < 0


def test_targets_holding_names_the_conditions_whose_target_holds_a_point() -> None:
    two_target, two_source = make_task("two-target"), make_task("two-source")
    up, down = two_target.target("up").xy, two_target.target("down").xy
    assert two_target.targets_holding(up) == ["up"]
    assert two_target.targets_holding((down[0] + 0.03, down[1])) == ["down"]  # inside 3.5 cm
    assert two_target.targets_holding((down[0] + 0.04, down[1])) == []
    assert two_target.targets_holding((*two_target.source("up").xy, 0.02)) == []  # (x, y, z)
    # Two-Source has one target for both conditions
    assert two_source.targets_holding(two_source.target("up").xy) == ["up", "down"]
