"""The bilateral loop on the MuJoCo workcell: blocked follower, autonomous mode, faults."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.controller.control.config import ControllerConfig
from services.controller.control.controller import FOLLOWER, LEADER, BilateralController
from services.controller.control.loop import BilateralLoop
from services.controller.control.models import PlanarGravity
from services.controller.control.modes import Mode
from services.controller.runtime.looptimer import LoopTimer
from services.controller.sim.operator import ScriptedOperator
from services.controller.sim.workcell_pair import WorkcellPair
from services.simulator.layout import TWO_TARGET
from services.simulator.planner import JointTrajectory, Waypoint, arm_pose
from services.simulator.tasks import HOME
from services.simulator.workcell import Workcell


def _cell(start: np.ndarray) -> Workcell:
    cell = Workcell.for_layout(TWO_TARGET)
    cell.reset()
    cell.set_ball("ball", np.array([0.35, -0.3, 0.02]))  # out of the way
    for arm in (cell.leader, cell.follower):
        arm.set_state(start)
    cell.forward()
    return cell


def _contact_torque(cell: Workcell) -> np.ndarray:
    """(5,) joint torque that contacts apply to the follower now (J^T f over its contacts)."""
    m, d = cell.model, cell.data
    tau, f6, jacp = np.zeros(m.nv), np.zeros(6), np.zeros((3, m.nv))
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        force = c.frame.reshape(3, 3).T @ f6[:3]  # world force on geom2 (normal 1 -> 2)
        for geom, sign in ((c.geom1, -1.0), (c.geom2, 1.0)):
            body = int(m.geom_bodyid[geom])
            if m.body(body).name.startswith("follower/"):
                mujoco.mj_jac(m, d, jacp, None, c.pos, body)
                tau += sign * jacp.T @ force
    return tau[
        [
            int(m.joint(f"follower/{n}").dofadr[0])
            for n in ("joint1", "joint2", "joint3", "joint4", "gripper")
        ]
    ]


def test_nominal_gravity_matches_the_workcell() -> None:
    """The RFOB's planar gravity model (numbers in the config) against MuJoCo's own bias force
    at rest: within 1 mN*m at random poses."""
    cell = _cell(np.zeros(5))
    model = PlanarGravity(ControllerConfig().gravity)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = np.array([*rng.uniform(-1.2, 1.2, size=4), 0.005])
        cell.follower.set_state(q)
        cell.forward()
        assert np.allclose(model(q), cell.follower.gravity_torque(), atol=1e-3)


def test_blocked_follower_stops_leader_and_forces_balance() -> None:
    """The hand pushes the leader's fingertips 5 cm down; the follower's fingers hit the table.

    After 2 s: the leader has stopped short of the hand's target (it is held by the follower's
    contact, not by anything it touches itself), positions agree, and the RFOB torques satisfy
    the action-reaction law. Tolerances: ``tau_l + tau_f`` is what the law drives to zero
    (steady state needs both acceleration references zero), so 0.01 N*m; each estimate against
    the true contact or hand torque 0.15 N*m, because MuJoCo's frictionloss (0.1 N*m per joint)
    is static friction the RFOB cannot see at rest (its model is zero at zero velocity), plus a
    few mN*m of gravity-model error. The push itself is about 1.4 N*m on joint2."""
    start = arm_pose(np.array([0.2, 0.0, 0.05]), 0.0)
    push = arm_pose(np.array([0.2, 0.0, 0.0]), 0.0)  # the table stops the fingertips earlier
    cell = _cell(start)
    plant = WorkcellPair(cell)
    ctrl = BilateralController(ControllerConfig(), plant.read_angles())
    ctrl.set_mode("teleop")
    hand = ScriptedOperator(JointTrajectory(start, [Waypoint(push, 1.0, "push")]), plant)
    loop = BilateralLoop(ctrl, plant, LoopTimer("lockstep"), [hand])
    loop.run(2500)
    assert ctrl.mode is Mode.TELEOP, ctrl.fault_reason
    tau_l, tau_f = ctrl.torque[LEADER], ctrl.torque[FOLLOWER]
    contact = _contact_torque(cell)
    assert abs(contact[1]) > 1.0  # the follower really is pushing on the table
    assert np.max(np.abs(ctrl.velocity[LEADER])) < 5e-3  # the leader stopped ...
    assert ctrl.angle[LEADER, 1] < push[1] - 0.05  # ... short of where the hand wants it
    assert np.max(np.abs(ctrl.angle[LEADER] - ctrl.angle[FOLLOWER])) < 5e-4
    assert np.max(np.abs(tau_l + tau_f)) < 0.01
    assert np.max(np.abs(tau_f + contact)) < 0.15  # follower estimate = reaction on the table
    assert np.max(np.abs(tau_l + hand.torque)) < 0.15  # the hand feels that reaction
    cell.check()


def _autonomous_run(reference, ticks: int) -> tuple[BilateralController, Workcell, float]:
    start = HOME.copy()
    cell = _cell(start)
    plant = WorkcellPair(cell)
    ctrl = BilateralController(ControllerConfig(), plant.read_angles())
    ctrl.set_mode("autonomous")
    worst = 0.0
    for k in range(ticks):
        t = (k + 1) * 0.001
        ctrl.set_leader_reference(*reference(start, t))
        plant.write_currents(ctrl.step(plant.read_angles()))
        plant.advance()
        if ctrl.mode is Mode.AUTONOMOUS and k > 200:
            worst = max(worst, float(np.max(np.abs(ctrl.reference[0] - ctrl.angle[FOLLOWER]))))
    return ctrl, cell, worst


def _sine(start: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    amp = np.array([0.3, 0.2, -0.2, 0.1, 0.004])
    w = 2 * np.pi * 0.5
    return start + amp * np.sin(w * t), amp * w * np.cos(w * t), np.zeros(5)


def test_autonomous_follower_tracks_external_leader() -> None:
    """Predicted leader angle/velocity (torque 0, free space) drive the follower: it tracks the
    0.5 Hz reference within 6 mrad (joint; m for the gripper) while staying in autonomous."""
    ctrl, cell, worst = _autonomous_run(_sine, 3000)
    assert ctrl.mode is Mode.AUTONOMOUS, ctrl.fault_reason
    assert worst < 6e-3  # measured 3.7e-3
    cell.check()


@pytest.mark.parametrize("bad", [np.nan, 5.0])
def test_bad_autonomous_reference_faults_and_sim_stays_finite(bad: float) -> None:
    """A NaN or out-of-range predicted angle at 0.5 s: fault latches, the follower brakes to a
    stop near where it was, and the simulator never sees a NaN."""

    def reference(start: np.ndarray, t: float):
        angle, vel, tau = _sine(start, t)
        if t >= 0.5:
            angle[1] = bad
        return angle, vel, tau

    ctrl, cell, _ = _autonomous_run(reference, 1500)
    assert ctrl.mode is Mode.FAULT
    assert "reference angle of joint2" in ctrl.fault_reason
    assert np.all(np.isfinite(cell.data.qpos)) and np.all(np.isfinite(cell.data.ctrl))
    assert np.max(np.abs(ctrl.velocity)) < 0.05
    cell.check()


@pytest.mark.parametrize("mode", ["hold", "teleop"])
def test_untouched_pair_stays_put(mode: str) -> None:
    """Nobody touches the leader: in hold and in teleop the gravity-loaded pair (0.19 N*m on
    joint2, 0.27 on joint3 at this pose) stays within 0.5 mrad of its start for 3 s."""
    cell = _cell(HOME)
    plant = WorkcellPair(cell)
    ctrl = BilateralController(ControllerConfig(), plant.read_angles())
    ctrl.set_mode(mode)
    BilateralLoop(ctrl, plant, LoopTimer("lockstep")).run(3000)
    assert ctrl.mode.value == mode
    assert np.max(np.abs(plant.read_angles() - HOME)) < 5e-4
    weight = PlanarGravity(ControllerConfig().gravity)(HOME)
    assert np.min(np.abs(weight[1:3])) > 0.15
    # the DOB carries the weight (up to the 0.1 N*m static friction that may help)
    assert np.allclose(ctrl.disturbance[FOLLOWER], weight, atol=0.1)
