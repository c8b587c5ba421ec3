"""Every scene compiles and steps without warnings or NaN; the model follows the design rules."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.simulator.assets import HIDDEN_GROUP, LEADER_PREFIX
from services.simulator.check import hold_step
from services.simulator.errors import SceneError, UnknownNameError
from services.simulator.tasks import TASKS, make_task
from services.simulator.workcell import Workcell


@pytest.mark.parametrize("task_name", sorted(TASKS))
def test_scene_compiles_and_steps_one_second_cleanly(task_name: str) -> None:
    task = make_task(task_name)
    cell = Workcell.for_layout(task.layout)
    for condition in task.conditions:
        episode = task.reset(cell, condition, seed=3)
        hold_step(cell, 1000)
        cell.check()
        assert cell.time == pytest.approx(1.0)
        np.testing.assert_allclose(cell.follower.angles(), episode.start_angles, atol=0.01)
        np.testing.assert_allclose(cell.ball().pos[:2], episode.source_xy, atol=1e-3)


def test_unpowered_arm_falls_but_stays_finite() -> None:
    cell = make_task("two-source").build_workcell()
    make_task("two-source").reset(cell, "down", seed=0)
    start = cell.follower.angles()
    cell.step(1000)
    cell.check()
    assert np.max(np.abs(cell.follower.angles() - start)) > 0.1


def test_check_reports_nan() -> None:
    cell = make_task("two-target").build_workcell()
    cell.data.qvel[0] = np.nan
    with pytest.raises(SceneError, match="non-finite"):
        cell.check()


def test_model_options(two_target: Workcell) -> None:
    model = two_target.model
    assert model.opt.timestep == 0.001
    assert model.vis.quality.shadowsize == 0
    assert model.vis.quality.offsamples == 0
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_leader_collides_with_nothing_and_is_hidden(two_target: Workcell) -> None:
    model = two_target.model
    leader_bodies = {i for i in range(model.nbody) if model.body(i).name.startswith(LEADER_PREFIX)}
    geoms = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in leader_bodies]
    assert geoms
    for g in geoms:
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        assert model.geom_group[g] == HIDDEN_GROUP


def test_only_pads_palm_ball_table_and_rims_collide(two_target: Workcell) -> None:
    model = two_target.model
    colliding = {
        model.geom(g).name
        for g in range(model.ngeom)
        if model.geom_contype[g] or model.geom_conaffinity[g]
    }
    allowed = {"table", "ball", "follower/palm", "follower/pad_left", "follower/pad_right"}
    assert {n for n in colliding if "/rim" not in n} == allowed


def test_gripper_mimic_finger_follows_the_slide() -> None:
    cell = make_task("two-target").build_workcell()
    make_task("two-target").reset(cell, "up", seed=0)
    for _ in range(500):
        torque = np.zeros(5)
        torque[4] = 1.0
        cell.follower.set_torque(torque + cell.follower.gravity_torque() * [1, 1, 1, 1, 0])
        cell.step()
    slide = cell.follower.angles()[4]
    mimic = cell.data.joint("follower/gripper_mimic").qpos[0]
    assert slide > 0.015
    assert mimic == pytest.approx(slide, abs=5e-4)
    left = cell.data.body("follower/gripper_left").xpos
    right = cell.data.body("follower/gripper_right").xpos
    assert np.linalg.norm(left - right) == pytest.approx(0.042 + 2 * slide, abs=1e-3)


def test_external_torque_moves_the_leader_only() -> None:
    cell = make_task("two-target").build_workcell()
    make_task("two-target").reset(cell, "up", seed=0)
    follower0, leader0 = cell.follower.angles(), cell.leader.angles()
    cell.leader.set_external_torque(np.array([1.0, 0, 0, 0, 0]))
    cell.step(200)
    assert cell.leader.angles()[0] - leader0[0] > 0.05
    assert cell.follower.angles()[0] == pytest.approx(follower0[0], abs=1e-6)


def test_unknown_name_is_a_clear_error(two_target: Workcell) -> None:
    with pytest.raises(UnknownNameError, match="nothing"):
        two_target.touching("nothing")


def test_joint_parameters_are_the_reference_ones(two_target: Workcell) -> None:
    model = two_target.model
    ranges = {
        "joint1": (-3.14159, 3.14159),
        "joint2": (-1.5, 1.5),
        "joint3": (-1.5, 1.4),
        "joint4": (-1.7, 1.97),
        "gripper": (-0.01, 0.019),
        "gripper_mimic": (-0.01, 0.019),
    }
    for arm in ("follower", "leader"):
        for name, limits in ranges.items():
            joint = model.joint(f"{arm}/{name}")
            np.testing.assert_allclose(joint.range, limits)
            dof = int(joint.dofadr[0])
            assert model.dof_frictionloss[dof] == pytest.approx(0.1)
            assert model.dof_armature[dof] == pytest.approx(0.1)


def test_finger_gap_spans_the_reference_range() -> None:
    """Inner gap between the pads: 0 at slide -0.01, ~5.8 cm at +0.019 (ball: 4 cm)."""
    cell = make_task("two-target").build_workcell()
    model, data = cell.model, cell.data
    gaps = []
    for slide in (-0.01, 0.019):
        cell.follower.set_state(np.array([0.0, 0.0, 0.0, 0.0, slide]))
        cell.forward()
        left, right = data.geom("follower/pad_left"), data.geom("follower/pad_right")
        half = model.geom("follower/pad_left").size[1]
        gaps.append(float(left.xpos[1] - right.xpos[1] - 2 * half))
    assert gaps[0] == pytest.approx(0.0, abs=1e-6)
    assert gaps[1] == pytest.approx(0.058, abs=1e-6)
