"""Mode transitions, and the limits: each breach gives its clamp and a latched fault."""

from __future__ import annotations

import numpy as np
import pytest

from services.controller.control.config import ControllerConfig
from services.controller.control.controller import FOLLOWER, LEADER, BilateralController
from services.controller.control.limits import LimitGuard
from services.controller.control.modes import Mode, ModeMachine
from services.controller.errors import ControllerError, ModeTransitionError

CFG = ControllerConfig()
POSE = np.array([0.1, -0.3, 0.4, 0.6, 0.005])


def _controller() -> BilateralController:
    return BilateralController(CFG, np.stack((POSE, POSE)))


def test_transition_table() -> None:
    m = ModeMachine()
    assert m.mode is Mode.HOLD
    assert m.request("teleop") is True
    with pytest.raises(ModeTransitionError, match="teleop to autonomous"):
        m.request(Mode.AUTONOMOUS)
    assert m.request("teleop") is False
    m.request("hold")
    m.request("autonomous")
    with pytest.raises(ModeTransitionError, match="fault"):
        m.request("fault")
    m.fault("e-stop")
    m.fault("second reason is not kept")
    assert (m.mode, m.fault_reason) == (Mode.FAULT, "e-stop")
    for target in ("hold", "teleop", "autonomous"):
        with pytest.raises(ModeTransitionError, match="reset_fault"):
            m.request(target)
    m.reset_fault()
    assert (m.mode, m.fault_reason) == (Mode.HOLD, None)
    with pytest.raises(ValueError):
        m.request("dance")


def test_nan_reference_is_replaced_and_faults() -> None:
    c = _controller()
    c.set_mode("autonomous")
    angle = POSE.copy()
    angle[2] = np.nan
    c.set_leader_reference(angle, np.zeros(5), np.zeros(5))
    assert c.mode is Mode.FAULT
    assert "reference angle of joint3 is not finite" in c.fault_reason
    assert c.reference[0, 2] == pytest.approx(POSE[2])  # the follower's own angle: no motion
    current = c.step(np.stack((POSE, POSE)))
    assert np.all(np.isfinite(current))


@pytest.mark.parametrize(
    ("row", "joint", "value", "clamped", "words"),
    [
        (0, 1, 2.0, 1.5, "reference angle of joint2 out of range"),
        (0, 4, -0.05, -0.01, "reference angle of gripper out of range"),
        (1, 0, 50.0, 4.8, "reference velocity of joint1 out of range"),
        (2, 3, -9.0, -4.1, "reference torque of joint4 out of range"),
    ],
)
def test_reference_past_limit_is_clipped_and_faults(
    row: int, joint: int, value: float, clamped: float, words: str
) -> None:
    c = _controller()
    c.set_mode("autonomous")
    ref = np.stack((POSE, np.zeros(5), np.zeros(5)))
    ref[row, joint] = value
    c.set_leader_reference(*ref)
    assert c.mode is Mode.FAULT and words in c.fault_reason
    assert c.reference[row, joint] == pytest.approx(clamped)
    others = np.ones(ref.shape, dtype=bool)
    others[row, joint] = False
    assert np.allclose(c.reference[others], ref[others])


def test_in_range_reference_is_kept() -> None:
    c = _controller()
    c.set_mode("autonomous")
    c.set_leader_reference(POSE + 0.01, np.full(5, 0.1), np.full(5, 0.2))
    assert c.mode is Mode.AUTONOMOUS and c.fault_reason is None
    assert np.allclose(c.reference[0], POSE + 0.01)


def test_current_past_saturation_is_clipped_then_faults() -> None:
    """A follower that cannot reach its pose (a big, constant error) asks for more than the
    motor gives: the current is clipped every tick and fault latches after 0.5 s, not before."""
    leader = POSE.copy()
    leader[1] += 0.4  # 0.4 rad error -> Kp * 0.4 = 360 rad/s^2 -> way past 2.3 A
    angles = np.stack((leader, POSE))
    c = BilateralController(CFG, angles)
    c.set_mode("teleop")
    ticks = round(CFG.limits.saturation_fault_s / CFG.dt)
    limit = np.array(CFG.motor.current_limit)
    for _ in range(ticks - 1):
        current = c.step(angles)
        assert np.all(np.abs(current) <= limit + 1e-12)
    assert c.mode is Mode.TELEOP
    assert np.abs(current[FOLLOWER, 1]) == pytest.approx(limit[1])
    c.step(angles)
    assert c.mode is Mode.FAULT
    assert "current of joint2 (leader) saturated for 500 ticks" in c.fault_reason


def test_nan_measurement_gives_finite_current_and_faults() -> None:
    c = _controller()
    c.set_mode("teleop")
    bad = np.stack((POSE, POSE))
    bad[LEADER, 0] = np.nan
    current = c.step(bad)
    assert c.mode is Mode.FAULT
    assert "measured angle of joint1 (leader) is not finite" in c.fault_reason
    assert np.all(np.isfinite(current))
    for _ in range(5):  # stays finite while faulted, even with NaN observer state
        assert np.all(np.isfinite(c.step(bad)))
    with pytest.raises(ControllerError, match="not finite"):
        c.reset_fault()  # the sensor still reads NaN
    good = np.stack((POSE, POSE))
    c.step(good)
    c.reset_fault()  # readings are back: observers restart, hold works again
    assert c.mode is Mode.HOLD
    for _ in range(20):
        current = c.step(good)
    assert c.mode is Mode.HOLD and np.all(np.isfinite(current)) and np.all(np.isfinite(c.torque))


def test_measured_angle_past_range_faults() -> None:
    c = _controller()
    c.set_mode("teleop")
    past = np.stack((POSE, POSE))
    past[FOLLOWER, 3] = CFG.limits.angle_max[3] + 2 * CFG.limits.angle_margin[3]
    c.step(past)
    assert c.mode is Mode.FAULT
    assert "measured angle of joint4 (follower) out of range" in c.fault_reason


def test_teleop_leader_past_range_is_clipped_for_the_follower() -> None:
    """A leader pushed just past joint2's range (inside the fault margin) drives the follower
    only to the range edge: its acceleration reference aims at the limit, not the leader."""
    angles = np.zeros((2, 5))
    angles[LEADER, 1] = angles[FOLLOWER, 1] = CFG.limits.angle_max[1] + 0.02
    c = BilateralController(CFG, angles)
    c.set_mode("teleop")
    c.step(angles)
    assert c.mode is Mode.TELEOP
    assert c.acceleration[FOLLOWER, 1] < 0.0  # pulled back toward 1.5 rad


def test_fault_brakes_and_reset_returns_to_hold() -> None:
    c = _controller()
    c.set_mode("teleop")
    c.fault("e-stop")
    assert c.mode is Mode.FAULT
    with pytest.raises(ModeTransitionError):
        c.set_mode("teleop")
    c.reset_fault()
    assert c.mode is Mode.HOLD and np.allclose(c.hold_pose, np.stack((POSE, POSE)))


def test_guard_current_nan_is_zeroed() -> None:
    g = LimitGuard(CFG)
    cur = np.zeros((2, 5))
    cur[1, 4] = np.inf
    out, reason = g.saturate_current(cur)
    assert reason == "current of gripper (follower) is not finite" and np.all(out == 0.0)
