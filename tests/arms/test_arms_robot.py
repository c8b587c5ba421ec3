"""The robot service's logic on the emulated Dynamixel pair: the same Robot, its scene's plant
a MirroredPair. A motor fault ends the episode with a fault event naming it, the follower's
torque off; e-stop turns torque off and clear_fault back on."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator

import numpy as np
import pytest
from test_arms_dynamixel import follower_stopped

from bivla.messages import ControlAction, ControlRequest, EventKind, Outcome, RobotMode
from services.arms.dynamixel import open_pair
from services.arms.emulator.bus import emulated_calibration
from services.arms.mirror import MirroredPair
from services.controller.control.modes import Mode
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings

TELEOP = ControlRequest(mode=RobotMode.TELEOP)


class Outputs:
    def __init__(self) -> None:
        self.samples: list = []
        self.events: list = []

    def joints(self, sample) -> None:
        self.samples.append(sample)

    def frame(self, frame) -> None:
        pass

    def event(self, event) -> None:
        self.events.append(event)


@contextlib.contextmanager
def robot_on(buses, settings) -> Iterator[tuple[Robot, Outputs]]:
    outputs = Outputs()
    with open_pair(settings, emulated_calibration()) as pair:
        robot = Robot(
            RobotSettings(clock="lockstep"),
            outputs,
            frames_wanted=lambda: False,
            plant_factory=lambda workcell: MirroredPair(pair, workcell),
        )
        try:
            yield robot, outputs
        finally:
            robot.close()


def test_the_robot_runs_on_the_emulated_arms_and_the_workcell_mirrors_them(buses, settings):
    with robot_on(buses, settings) as (robot, outputs):
        robot.execute(ControlAction.START, TELEOP)
        for _ in range(50):
            robot.tick()
        times = np.array([s.time for s in outputs.samples])
        assert np.allclose(np.diff(times), 0.001)  # the mirror advances the workcell's clock
        seen = outputs.samples[-1].follower[0]  # the angles the controller got last tick
        np.testing.assert_allclose(robot.scene.workcell.follower.angles(), seen)
        np.testing.assert_allclose(seen, emulated_calibration().follower.angles(
            np.array([round(m.theta / (2 * np.pi / 4096)) for m in buses[1].motors.values()])
        ), atol=0.02)  # fmt: skip
        assert robot.scene.controller.mode is Mode.TELEOP, robot.scene.controller.fault_reason
        assert buses[1].ticks >= 50  # one sync write per tick reached the follower's bus


@pytest.mark.parametrize(
    ("inject", "reason"),
    [
        (lambda b: b[1].motor(12).fail(1 << 5), r"ID 12 \(joint2\): hardware error: overload"),
        (lambda b: b[0].unplug(), "leader arm on .* the port failed"),
        (lambda b: setattr(b[1].motor(11), "silent", True), "ID 11 .*no status packet"),
    ],
)
def test_a_hardware_fault_ends_the_episode_with_its_reason(buses, settings, inject, reason):
    with robot_on(buses, settings) as (robot, outputs):
        robot.execute(ControlAction.START, TELEOP)
        robot.tick()
        inject(buses)
        for _ in range(5):
            robot.tick()
        faults = [e for e in outputs.events if e.kind is EventKind.FAULT]
        assert len(faults) == 1
        assert faults[0].reason == robot.scene.controller.fault_reason
        assert re.search(reason, faults[0].reason)
        ended = [e for e in outputs.events if e.kind is EventKind.EPISODE_ENDED]
        assert ended[0].outcome is Outcome.FAULT
        assert follower_stopped(buses)


def test_estop_turns_torque_off_and_clear_fault_on(buses, settings):
    with robot_on(buses, settings) as (robot, _):
        robot.execute(ControlAction.ESTOP, ControlRequest())
        robot.tick()
        assert follower_stopped(buses)
        robot.execute(ControlAction.CLEAR_FAULT, ControlRequest())
        robot.tick()
        buses[1].drain()
        assert robot.scene.controller.mode is Mode.HOLD
        assert all(m.torque_on for m in buses[1].motors.values())
