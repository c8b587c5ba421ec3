"""The real arm pair: two OpenManipulator-X on two Dynamixel buses, in current control.

:class:`DynamixelPair` implements the control loop's arm-pair seam (``read_angles`` (2, 5) rad /
m, ``write_currents`` (2, 5) A, ``advance``), plus ``halt`` / ``resume`` (torque off / on) and
``close``. Each tick is one sync read (present current, velocity, position) and one sync write
(goal current) per arm. Any failure raises a :class:`~bivla.errors.PlantFault` subclass after
the torque of both arms went off (or, for a lost follower port, after the follower's Bus
Watchdog is the only thing that stops it); the loop turns it into a ``fault``.

Currents in the seam are the simulator's: joint1..4 are XM430-W350 as in the simulation and pass
through; the gripper's current is that of the simulated slide (force = 1.071 N/A x current),
converted to the real gripper motor's current through ``gripper_m_per_rad``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from bivla.errors import PlantFault
from services.arms import table
from services.arms.bus import ArmBus, arm_buses
from services.arms.calibration import Calibration
from services.arms.errors import LimitFault
from services.arms.settings import ARMS, ArmsSettings
from services.arms.units import RAD_PER_COUNT, RAD_S_PER_VELOCITY_UNIT
from services.simulator.motor import XL430_W250_SLIDE

JOINTS = ("joint1", "joint2", "joint3", "joint4", "gripper")


class DynamixelPair:
    """Both arms; build with :func:`open_pair`. Arrays are ``(2, 5)``, leader row 0."""

    def __init__(self, buses: tuple[ArmBus, ArmBus], calibration: Calibration,
                 settings: ArmsSettings) -> None:  # fmt: skip
        self.buses = buses
        cal = [calibration.arm(a) for a in ARMS]
        motors = settings.motors()
        self._zero = np.array([c.zero for c in cal], dtype=np.float64)
        self._scale = np.array([c.scale() for c in cal])
        self._lo, self._hi = np.array(settings.angle_min), np.array(settings.angle_max)
        self._max_current = np.array(settings.max_current)
        self._amp_per_unit = np.array([m.amp_per_unit for m in motors])
        # seam A -> motor A: the direction; the gripper through force and its gearing
        self._to_motor = np.array([np.asarray(c.direction, dtype=np.float64) for c in cal])
        for row, c in enumerate(cal):
            self._to_motor[row, 4] *= XL430_W250_SLIDE.kt * c.gripper_m_per_rad
            self._to_motor[row, 4] /= motors[4].torque_constant
        self._limit_raw = np.zeros((2, 5))
        self._watchdog = settings.bus_watchdog_ms // 20
        self._last_write = time.monotonic()
        self.fault: PlantFault | None = None
        """The bus or motor failure that stopped the arms for good (restart to clear)."""
        self.halted = True
        self.velocity = np.zeros((2, 5))
        """Present velocities of the last read, rad/s (gripper m/s)."""
        self.current = np.zeros((2, 5))
        """Present currents of the last read, motor A."""

    # -- the seam -----------------------------------------------------------------------
    def read_angles(self) -> np.ndarray:
        if self.fault is not None:
            raise type(self.fault)(str(self.fault))
        counts = np.empty((2, 5))
        for row, bus in enumerate(self.buses):
            position, velocity, current = self._guard(bus.read_present)
            counts[row] = position
            self.velocity[row] = velocity * RAD_S_PER_VELOCITY_UNIT / RAD_PER_COUNT
            self.current[row] = current * self._amp_per_unit
        self.velocity *= self._scale
        angles = (counts - self._zero) * self._scale
        if not self.halted:
            self._check_range(angles)
        return angles

    def write_currents(self, current: np.ndarray) -> None:
        if self.fault is not None or self.halted:
            return  # torque is off: nothing to drive
        current = np.asarray(current, dtype=np.float64)
        if current.shape != (2, 5) or not np.all(np.isfinite(current)):
            self.halt()
            raise LimitFault(f"current command not a finite (2, 5) array: {current!r}")
        amps = np.clip(current, -self._max_current, self._max_current) * self._to_motor
        raw = np.clip(np.rint(amps / self._amp_per_unit), -self._limit_raw, self._limit_raw)
        if self._watchdog and time.monotonic() - self._last_write > self._watchdog * 0.01:
            self._guard(self._arm_watchdogs)  # a long gap may have tripped it
        for row, bus in enumerate(self.buses):
            self._guard(bus.write_currents, raw[row].astype(int).tolist())
        self._last_write = time.monotonic()

    def advance(self) -> None:
        """Real time passes by itself: nothing to do."""

    # -- torque -------------------------------------------------------------------------
    def start(self) -> None:
        """Configure every motor (torque off: current control, Bus Watchdog; read the Current
        Limit), check the pose is in range, then torque on with zero current."""
        for row, bus in enumerate(self.buses):
            bus.torque_off()
            bus.write_all(table.OPERATING_MODE, table.CURRENT_CONTROL_MODE)
            self._limit_raw[row] = [bus.read(i, table.CURRENT_LIMIT) for i in bus.ids]
        self.halted = False
        self.read_angles()  # LimitFault (torque stays off) when an arm is out of range
        self.halted = True
        self.resume()

    def halt(self) -> None:
        """Torque off on both arms now (e-stop, a fault, exit); the arms go limp."""
        self.halted = True
        for bus in self.buses:
            bus.torque_off()

    def resume(self) -> None:
        """Torque on again at zero current, after :meth:`halt` (clear fault).

        Raises:
            PlantFault: a bus or motor fault happened (restart the robot), or an arm is out of
                range (move it back by hand first).
        """
        if self.fault is not None:
            raise type(self.fault)(f"{self.fault}; restart the robot once it is fixed")
        angles = self.read_angles()
        self._check_range(angles)
        self._guard(self._arm_watchdogs)
        for bus in self.buses:
            self._guard(bus.write_all, table.GOAL_CURRENT, 0)
            self._guard(bus.write_all, table.TORQUE_ENABLE, 1)
        self._last_write = time.monotonic()
        self.halted = False

    def close(self) -> None:
        """Torque off (best effort) and close both ports."""
        self.halt()
        for bus in self.buses:
            bus.close()

    # -- helpers ------------------------------------------------------------------------
    def _arm_watchdogs(self) -> None:
        for bus in self.buses:
            bus.write_all(table.BUS_WATCHDOG, 0)  # clears a tripped watchdog
            if self._watchdog:
                bus.write_all(table.BUS_WATCHDOG, self._watchdog)

    def _check_range(self, angles: np.ndarray) -> None:
        outside = (angles < self._lo) | (angles > self._hi)
        if outside.any():
            row, joint = (int(i) for i in np.argwhere(outside)[0])
            self.halt()
            raise LimitFault(
                f"{ARMS[row]} {JOINTS[joint]} at {angles[row, joint]:.3f} is outside its range "
                f"[{self._lo[joint]:.3f}, {self._hi[joint]:.3f}] (rad; m for the gripper); "
                "torque is off: move the arm back by hand, then clear the fault"
            )

    def _guard(self, function: Callable[..., Any], *args: Any) -> Any:
        """Run a bus call; on a fault latch it and turn both arms' torque off."""
        try:
            return function(*args)
        except PlantFault as exc:
            self.fault = exc
            self.halt()
            raise


@contextlib.contextmanager
def open_pair(settings: ArmsSettings, calibration: Calibration) -> Iterator[DynamixelPair]:
    """Open both ports, configure and torque on; torque off and close on exit.

    Raises:
        PortUnavailable / PlantFault / ConfigError: a port, a motor or a setting is wrong.
    """
    with contextlib.ExitStack() as stack:
        buses = arm_buses(settings)
        for bus in buses:
            bus.open()
            stack.callback(bus.close)
        pair = DynamixelPair((buses[0], buses[1]), calibration, settings)
        stack.callback(pair.halt)
        pair.start()
        yield pair
