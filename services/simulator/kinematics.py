"""Analytic kinematics of the OpenManipulator-X (base yaw + a planar 3-link arm with pitch).

Frames and lengths are those of ``robot.xml`` (taken from the ROBOTIS reference). Positions are
in the arm's base frame (m); joint angles in rad. The *pitch* ``phi`` is the angle of the wrist
link below the horizontal (``phi = pi/2``: gripper pointing straight down); with the joint axes
of the model ``phi = q2 + q3 + q4``. The tool centre point (TCP) lies ``TCP_OFFSET`` along the
wrist link from joint 4, between the finger pads.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from services.simulator.errors import UnreachableError

YAW_AXIS_X: Final = 0.012
"""x of the joint-1 axis in the base frame (m)."""
SHOULDER_Z: Final = 0.0765
"""Height of the joint-2 axis above the base (m)."""
UPPER_ARM: Final = (0.024, 0.128)
"""Joint 2 -> joint 3 in the link-3 frame at q2 = 0: (forward, up) (m)."""
FOREARM: Final = 0.124
"""Joint 3 -> joint 4 (m)."""
TCP_OFFSET: Final = 0.126
"""Joint 4 -> tool centre point along the wrist link (m)."""
JOINT_LIMITS: Final = np.array([[-3.14159, 3.14159], [-1.5, 1.5], [-1.5, 1.4], [-1.7, 1.97]])
"""(4, 2) lower/upper limits of joints 1-4 (rad)."""

_L1: Final = math.hypot(*UPPER_ARM)
_ALPHA0: Final = math.atan2(UPPER_ARM[1], UPPER_ARM[0])


def forward(q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """TCP position (3,) in the base frame (m) and pitch (rad) for joint angles ``q`` (>= 4,)."""
    q1, q2, q3, q4 = (float(v) for v in q[:4])
    a = _ALPHA0 - q2
    b = -(q2 + q3)
    phi = q2 + q3 + q4
    r = _L1 * math.cos(a) + FOREARM * math.cos(b) + TCP_OFFSET * math.cos(phi)
    z = SHOULDER_Z + _L1 * math.sin(a) + FOREARM * math.sin(b) - TCP_OFFSET * math.sin(phi)
    pos = np.array([YAW_AXIS_X + r * math.cos(q1), r * math.sin(q1), z])
    return pos, phi


def inverse(pos: NDArray[np.float64], pitch: float) -> NDArray[np.float64]:
    """Joint angles (4,) (rad) putting the TCP at ``pos`` (3,) (m) with ``pitch`` (rad).

    Elbow-up solution. Raises :class:`UnreachableError` when the point is out of reach or the
    solution breaks a joint limit.
    """
    x, y, z = (float(v) for v in pos)
    dx = x - YAW_AXIS_X
    q1 = math.atan2(y, dx)
    r = math.hypot(dx, y)
    wr = r - TCP_OFFSET * math.cos(pitch)
    wz = z + TCP_OFFSET * math.sin(pitch) - SHOULDER_Z
    cos_bend = (wr * wr + wz * wz - _L1 * _L1 - FOREARM * FOREARM) / (2 * _L1 * FOREARM)
    if not -1.0 <= cos_bend <= 1.0:
        raise UnreachableError(f"TCP {pos} at pitch {pitch:.3f} rad is out of reach")
    bend = math.acos(cos_bend)
    a = math.atan2(wz, wr) + math.atan2(FOREARM * math.sin(bend), _L1 + FOREARM * math.cos(bend))
    q2 = _ALPHA0 - a
    q3 = bend - a - q2
    q4 = pitch - q2 - q3
    q = np.array([q1, q2, q3, q4])
    if np.any(q < JOINT_LIMITS[:, 0]) or np.any(q > JOINT_LIMITS[:, 1]):
        raise UnreachableError(
            f"TCP {pos} at pitch {pitch:.3f} rad needs q={q.round(3)}, outside the joint limits"
        )
    return q
