"""Both cameras render RGB at a configurable size; the leader never appears in them."""

from __future__ import annotations

import numpy as np
import pytest

from services.simulator.cameras import Cameras, project
from services.simulator.errors import UnknownNameError
from services.simulator.tasks import make_task
from services.simulator.workcell import Workcell


@pytest.fixture(scope="module")
def cell() -> Workcell:
    cell = make_task("three-ball").build_workcell()
    make_task("three-ball").reset(cell, "up", seed=0)
    return cell


@pytest.mark.parametrize("size", [(96, 128), (360, 640)])
def test_render_both_cameras(cell: Workcell, size: tuple[int, int]) -> None:
    with Cameras(cell, size) as cameras:
        images = cameras.render_all()
    assert set(images) == {"overhead", "gripper"}
    for image in images.values():
        assert image.shape == (*size, 3)
        assert image.dtype == np.uint8
        assert image.std() > 10


def test_overhead_sees_the_ball_move(cell: Workcell) -> None:
    with Cameras(cell, (96, 128)) as cameras:
        before = cameras.render("overhead")
        pos = cell.ball().pos
        cell.set_ball("ball", pos + np.array([0.0, -0.06, 0.0]))
        cell.forward()
        after = cameras.render("overhead")
        cell.set_ball("ball", pos)
        cell.forward()
    assert np.abs(before.astype(int) - after).sum() > 1000


def test_leader_is_invisible(cell: Workcell) -> None:
    with Cameras(cell, (96, 128)) as cameras:
        before = cameras.render_all()
        start = cell.leader.angles()
        cell.leader.set_state(np.array([2.0, 1.0, -1.0, 1.0, 0.019]))
        cell.forward()
        after = cameras.render_all()
        cell.leader.set_state(start)
        cell.forward()
    for role in before:
        np.testing.assert_array_equal(before[role], after[role])


def test_unknown_camera(cell: Workcell) -> None:
    with Cameras(cell, (96, 128)) as cameras, pytest.raises(UnknownNameError, match="overhead"):
        cameras.render("side")


def test_a_view_taken_now_draws_the_same_pixels_later(cell: Workcell) -> None:
    with Cameras(cell, (96, 128)) as cameras:
        now = cameras.render("overhead")
        cameras.update("overhead")
        pos = cell.ball().pos
        cell.set_ball("ball", pos + np.array([0.0, -0.06, 0.0]))
        cell.forward()
        later = cameras.draw("overhead")  # the view of before the ball moved
        moved = cameras.render("overhead")
        cell.set_ball("ball", pos)
        cell.forward()
    np.testing.assert_array_equal(now, later)
    assert np.abs(moved.astype(int) - now.astype(int)).sum() > 0


@pytest.mark.parametrize("size", [(126, 224), (360, 640)])
def test_a_ball_projects_onto_its_own_pixels(cell: Workcell, size: tuple[int, int]) -> None:
    with Cameras(cell, size) as cameras:
        image = cameras.render("overhead").astype(int)
    for name in cell.ball_names():
        where = project(cell, "overhead", cell.ball(name).pos, size)
        assert where is not None
        x, y = (round(v) for v in where)
        red, green, _ = image[y, x]
        assert red - green > 80, (name, where, image[y, x])  # the orange ball, not the table
        far_red, far_green, _ = image[y, min(x + size[1] // 8, size[1] - 1)]
        assert far_red - far_green < 80  # and beside it, not orange: the point is the ball


def test_a_point_behind_a_camera_projects_nowhere(cell: Workcell) -> None:
    behind = cell.data.camera("overhead").xpos + np.array([0.0, 0.0, 0.3])  # above it
    assert project(cell, "overhead", behind, (90, 160)) is None
    with pytest.raises(UnknownNameError):
        project(cell, "side", behind, (90, 160))
