"""Motor model: current -> torque through K_t, saturated at the XM430/XL430 limits."""

from __future__ import annotations

import numpy as np
import pytest

from services.simulator.motor import XM430_W350, MotorModel
from services.simulator.tasks import make_task
from services.simulator.workcell import Workcell


def test_torque_constant_and_saturation() -> None:
    motors = MotorModel.omx()
    np.testing.assert_allclose(motors.max_torque, [4.1, 4.1, 4.1, 4.1, 1.5])
    torque = motors.torque(np.array([1.0, -1.0, 10.0, -10.0, 10.0]))
    np.testing.assert_allclose(torque, [XM430_W350.kt, -XM430_W350.kt, 4.1, -4.1, 1.5])
    np.testing.assert_allclose(
        motors.current(np.array([4.1, 0.0, 100.0, -2.0, 0.75])),
        [2.3, 0.0, 2.3, -2.0 / XM430_W350.kt, 0.7],
    )


def test_actuator_ctrlrange_is_the_saturation(two_target: Workcell) -> None:
    model = two_target.model
    for arm in ("follower", "leader"):
        for name, limit in zip(
            ("joint1", "joint2", "joint3", "joint4", "gripper"),
            MotorModel.omx().max_torque,
            strict=True,
        ):
            actuator = model.actuator(f"{arm}/{name}")
            np.testing.assert_allclose(actuator.ctrlrange, [-limit, limit])
            assert actuator.gear[0] == 1.0


def test_arm_current_command_reaches_ctrl_saturated() -> None:
    cell = make_task("two-target").build_workcell()
    cell.follower.set_current(np.array([1.0, 5.0, 0.0, 0.0, -3.0]))
    np.testing.assert_allclose(cell.follower.commanded_current(), [1.0, 2.3, 0.0, 0.0, -1.4])
    assert cell.data.actuator("follower/joint1").ctrl[0] == pytest.approx(XM430_W350.kt)
    assert cell.data.actuator("follower/joint2").ctrl[0] == pytest.approx(4.1)
    assert cell.data.actuator("follower/gripper").ctrl[0] == pytest.approx(-1.5)
    cell.step()
    np.testing.assert_allclose(cell.follower.motor_torque(), [XM430_W350.kt, 4.1, 0.0, 0.0, -1.5])
