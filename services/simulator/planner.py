"""Joint-space pick-and-place planner for the OpenManipulator-X.

:func:`plan_pick_place` turns a ball position and a target position into a
:class:`JointTrajectory`: waypoints from the analytic IK (:mod:`.kinematics`), joined by
minimum-jerk (quintic) segments, so ``sample(t)`` gives smooth angles (5,) and velocities (5,)
in :data:`bivla.joints.JOINT_NAMES` order (rad, rad/s; gripper m, m/s). A :class:`Variation`
adds human-like differences between demonstrations (overall speed, per-segment timing, small
pose offsets); the scripted teleoperator uses it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from services.simulator.errors import UnreachableError
from services.simulator.kinematics import inverse
from services.simulator.layout import BALL_RADIUS

GRIPPER_OPEN: Final = 0.017
"""Finger slide when approaching (m): 5.4 cm between the pads for a 4 cm ball."""
GRIPPER_CLOSED: Final = -0.006
"""Finger slide reference when grasping (m): beyond contact (0.01), so the fingers squeeze."""
GRIPPER_RELEASE: Final = 0.012
"""Finger slide when releasing (m): opens clear of the ball but inside the target rim."""
HOVER_Z: Final = 0.09
CARRY_Z: Final = 0.10
GRASP_Z: Final = BALL_RADIUS + 0.002
PLACE_Z: Final = BALL_RADIUS + 0.01
PITCHES: Final = (math.pi / 2, 1.45, 1.3, 1.15, 1.0)
"""Gripper pitches tried in order (rad below horizontal): straight down first."""


@dataclass(frozen=True)
class Waypoint:
    """Reach ``angles`` (5,) ``duration`` s after the previous waypoint; ``label`` names it."""

    angles: NDArray[np.float64]
    duration: float
    label: str


@dataclass(frozen=True)
class Variation:
    """Per-demonstration variation: ``time_scale`` (>1 slower), per-segment timing factors
    ``segment_scale`` (cycled), ``grasp_offset``/``place_offset`` (3,) m TCP offsets."""

    time_scale: float = 1.0
    segment_scale: tuple[float, ...] = (1.0,)
    grasp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    place_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def human(cls, seed: int) -> Variation:
        """A seeded, human-like variation: 0.85-1.2x speed, +-15% per segment, 3 mm offsets."""
        rng = np.random.default_rng([seed, 7])
        return cls(
            time_scale=float(rng.uniform(0.85, 1.2)),
            segment_scale=tuple(float(s) for s in rng.uniform(0.85, 1.15, size=12)),
            grasp_offset=(*(float(v) for v in rng.normal(0.0, 0.002, size=2)), 0.0),
            place_offset=(*(float(v) for v in rng.normal(0.0, 0.003, size=2)), 0.0),
        )


@dataclass
class JointTrajectory:
    """Minimum-jerk segments from ``start`` (5,) through ``waypoints``."""

    start: NDArray[np.float64]
    waypoints: Sequence[Waypoint]
    _times: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._times = np.cumsum([0.0, *(w.duration for w in self.waypoints)])

    @property
    def duration(self) -> float:
        """Total duration (s)."""
        return float(self._times[-1])

    def segment(self, t: float) -> int:
        """Index of the waypoint being approached at ``t`` (len(waypoints) after the end)."""
        return int(np.searchsorted(self._times, t, side="right")) - 1

    def label(self, t: float) -> str:
        """Label of the segment at ``t`` (``"done"`` after the end)."""
        k = self.segment(t)
        return self.waypoints[k].label if 0 <= k < len(self.waypoints) else "done"

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Reference angles (5,) and velocities (5,) at time ``t`` (s); holds at the ends."""
        k = self.segment(t)
        if k < 0:
            return self.start.copy(), np.zeros_like(self.start)
        if k >= len(self.waypoints):
            return self.waypoints[-1].angles.copy(), np.zeros_like(self.start)
        q0 = self.start if k == 0 else self.waypoints[k - 1].angles
        q1, length = self.waypoints[k].angles, self.waypoints[k].duration
        s = (t - self._times[k]) / length
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / length
        return q0 + (q1 - q0) * shape, (q1 - q0) * rate


def arm_pose(xyz: NDArray[np.float64], gripper: float) -> NDArray[np.float64]:
    """(5,) angles putting the TCP at ``xyz`` (3,) m (base frame) pointing as far down as
    reachable, with the finger slide at ``gripper`` (m)."""
    for pitch in PITCHES:
        try:
            return np.array([*inverse(xyz, pitch), gripper])
        except UnreachableError:
            continue
    raise UnreachableError(f"no gripper pitch reaches TCP {np.round(xyz, 3)}")


def plan_pick_place(
    start: NDArray[np.float64],
    ball_xy: tuple[float, float],
    target_xy: tuple[float, float],
    variation: Variation | None = None,
) -> JointTrajectory:
    """Pick the ball at ``ball_xy`` and place it at ``target_xy`` (m, base frame = world frame
    of the follower), starting from ``start`` (5,) and returning there."""
    var = variation or Variation()
    grasp = np.array([*ball_xy, GRASP_Z]) + np.asarray(var.grasp_offset)
    place = np.array([*target_xy, PLACE_Z]) + np.asarray(var.place_offset)
    up = np.array([0.0, 0.0, 1.0])
    steps = [
        (arm_pose(grasp + up * (HOVER_Z - GRASP_Z), GRIPPER_OPEN), 1.6, "approach"),
        (arm_pose(grasp, GRIPPER_OPEN), 1.0, "descend"),
        (arm_pose(grasp, GRIPPER_OPEN), 0.2, "settle"),
        (arm_pose(grasp, GRIPPER_CLOSED), 0.6, "close"),
        (arm_pose(grasp, GRIPPER_CLOSED), 0.3, "squeeze"),
        (arm_pose(grasp + up * (CARRY_Z - GRASP_Z), GRIPPER_CLOSED), 1.0, "lift"),
        (arm_pose(place + up * (CARRY_Z - PLACE_Z), GRIPPER_CLOSED), 1.6, "carry"),
        (arm_pose(place, GRIPPER_CLOSED), 1.0, "lower"),
        (arm_pose(place, GRIPPER_RELEASE), 0.5, "release"),
        (arm_pose(place, GRIPPER_RELEASE), 0.3, "let go"),
        (arm_pose(place + up * (CARRY_Z - PLACE_Z), GRIPPER_RELEASE), 0.8, "retreat"),
        (np.asarray(start, dtype=np.float64).copy(), 1.5, "home"),
    ]
    scales = var.segment_scale
    waypoints = [
        Waypoint(q, d * var.time_scale * scales[i % len(scales)], label)
        for i, (q, d, label) in enumerate(steps)
    ]
    return JointTrajectory(np.asarray(start, dtype=np.float64).copy(), waypoints)
