"""The simulated :class:`~services.controller.control.plant.ArmPair`: the MuJoCo workcell's leader
and follower arms (``services.simulator``), one physics step per tick."""

from __future__ import annotations

import numpy as np

from bivla.joints import JOINT_NAMES
from services.controller.control.filters import FloatArray
from services.simulator.assets import FOLLOWER_PREFIX, LEADER_PREFIX
from services.simulator.workcell import Workcell


class WorkcellPair:
    """The simulated pair: the workcell's leader and follower arms, one physics step per tick.

    Args:
        workcell: the MuJoCo workcell (its timestep must equal the control period).
        encoder_counts: counts per revolution to quantise revolute angles like a real encoder
            (the XM430 has 4096), or ``None`` for exact angles. The gripper slide is quantised to
            ``slide_resolution`` m when counts are given.
        slide_resolution: resolution of the gripper slide reading, m.
    """

    def __init__(
        self,
        workcell: Workcell,
        encoder_counts: int | None = None,
        slide_resolution: float = 1e-5,
    ) -> None:
        self.workcell = workcell
        self._arms = (workcell.leader, workcell.follower)
        joints = [
            [workcell.model.joint(prefix + name) for name in JOINT_NAMES]
            for prefix in (LEADER_PREFIX, FOLLOWER_PREFIX)
        ]
        self._qpos = np.array([[int(j.qposadr[0]) for j in arm] for arm in joints])
        self._qvel = np.array([[int(j.dofadr[0]) for j in arm] for arm in joints])
        self._quantum: FloatArray | None = None
        if encoder_counts is not None:
            q = np.full(5, 2.0 * np.pi / encoder_counts)
            q[4] = slide_resolution
            self._quantum = q

    def read_angles(self) -> FloatArray:
        angles = self.workcell.data.qpos[self._qpos]
        if self._quantum is not None:
            angles = np.round(angles / self._quantum) * self._quantum
        return angles

    def read_velocities(self) -> FloatArray:
        """True joint velocities ``(2, 5)`` (for the scripted operator's hand, not the law)."""
        return self.workcell.data.qvel[self._qvel]

    def write_currents(self, current: FloatArray) -> None:
        self._arms[0].set_current(current[0])
        self._arms[1].set_current(current[1])

    def apply_hand(self, torque: FloatArray) -> None:
        """Hand torque ``(5,)`` N*m (gripper N) on the leader's joints, held until changed."""
        self._arms[0].set_external_torque(torque)

    def advance(self) -> None:
        self.workcell.step()

    def halt(self) -> None:
        """Nothing: the simulation has no torque switch; the fault mode brakes the arms."""

    def resume(self) -> None:
        """Nothing (see :meth:`halt`)."""
