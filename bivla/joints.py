"""Joint naming and the layout of the 15-value joint state shared by every service.

An arm has 5 joints: ``joint1``..``joint4`` (revolute, rad) and ``gripper`` (the finger slide, m).
A joint state is a ``(3, 5)`` float64 array, rows ``angle`` (rad; m for the gripper),
``velocity`` (rad/s; m/s) and ``torque`` (N*m; N for the gripper), columns in
:data:`JOINT_NAMES` order. Flattened row-major it is the 15-vector used by the dataset
(``observation.state``, ``action``) and the policy, named by :data:`STATE_NAMES`.
"""

from __future__ import annotations

from typing import Final

JOINT_NAMES: Final = ("joint1", "joint2", "joint3", "joint4", "gripper")
QUANTITIES: Final = ("angle", "velocity", "torque")
N_JOINTS: Final = len(JOINT_NAMES)
STATE_DIM: Final = len(QUANTITIES) * N_JOINTS
STATE_NAMES: Final = tuple(f"{joint}.{q}" for q in QUANTITIES for joint in JOINT_NAMES)
ARMS: Final = ("leader", "follower")
