"""The robot service on real arms: the hardware pair drives the loop, and the simulated
workcell follows it kinematically, so the service's clock, joint samples, cameras and events
work as they do in simulation.

:class:`MirroredPair` is what the robot's scene gets as its plant: angles, currents and torque
go to the :class:`~services.arms.dynamixel.DynamixelPair`; each tick it also poses both
simulated arms at the measured angles and advances the workcell's time by one period (no
physics: the simulated ball does not move, and the cameras show the simulated scene with the
real arms' pose). :func:`plant_factory` opens the hardware for the robot's lifetime.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np

from services.arms import calibration
from services.arms.dynamixel import DynamixelPair, open_pair
from services.arms.settings import ArmsSettings
from services.controller.sim.scene import PlantFactory


class MirroredPair:
    """A :class:`DynamixelPair` whose measured pose the ``workcell`` shows.

    The encoders are read once per period: a second ``read_angles`` in the same period (a
    tick hook's) gets that reading, or the last good one when the read failed.
    """

    def __init__(self, hardware: DynamixelPair, workcell: Any) -> None:
        self.hardware, self.workcell = hardware, workcell
        self._arms = (workcell.leader, workcell.follower)
        self._last = np.stack([arm.angles() for arm in self._arms])
        self._read = False

    def read_angles(self) -> np.ndarray:
        if self._read:
            return self._last.copy()
        self._read = True
        angles = self.hardware.read_angles()
        for arm, row, velocity in zip(self._arms, angles, self.hardware.velocity, strict=True):
            arm.set_state(row, velocity)
        self._last = angles
        return angles.copy()

    def read_velocities(self) -> np.ndarray:
        """Present velocities ``(2, 5)`` of the last read, rad/s (gripper m/s)."""
        return self.hardware.velocity.copy()

    def write_currents(self, current: np.ndarray) -> None:
        self.hardware.write_currents(current)

    def apply_hand(self, torque: np.ndarray) -> None:
        """Nothing: a person's hand moves the real leader (a teleop episode's scripted hand
        pushes only a simulated one)."""

    def advance(self) -> None:
        self._read = False
        self.workcell.data.time += self.workcell.timestep
        self.workcell.kinematics()

    def halt(self) -> None:
        self.hardware.halt()

    def resume(self) -> None:
        self.hardware.resume()


@contextlib.contextmanager
def plant_factory(settings: ArmsSettings) -> Iterator[PlantFactory | None]:
    """``None`` for the simulated arms; for ``dynamixel``, open both arms (torque on) and yield
    ``workcell -> MirroredPair``; torque off and ports closed on exit.

    Raises:
        ConfigError / CalibrationError: a port or the calibration file is not given or invalid.
        PortUnavailable / PlantFault: the hardware cannot be reached or is not right.
    """
    if settings.arms == "sim":
        yield None
        return
    settings.ports()  # names the missing port before the calibration is asked for
    if settings.calibration is None:
        raise calibration.CalibrationError(
            "the dynamixel arms need a calibration file: BIVLA_ARMS_CALIBRATION "
            "(--calibration); make one with `bivla arms calibrate`"
        )
    with open_pair(settings, calibration.load(settings.calibration)) as pair:
        yield lambda workcell: MirroredPair(pair, workcell)
