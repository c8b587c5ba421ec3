"""Motor model: commanded current (A) -> joint torque (N*m) / gripper force (N), saturated.

Joints 1-4 are ROBOTIS XM430-W350 servos: stall torque 4.1 N*m at 2.3 A (12 V datasheet), so the
torque constant is taken as ``K_t = 4.1 / 2.3 = 1.783 N*m/A`` and the current saturates at
2.3 A. The gripper slide is driven by an XL430-W250 (stall 1.5 N*m at 1.4 A); the reference model
saturates the slide at 1.5 N, so the slide's force constant is ``1.5 / 1.4 = 1.071 N/A`` with the
current saturating at 1.4 A. The MJCF actuators are torque/force motors with gear 1 and ctrlrange
at these saturations, so ctrl = torque.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

try:  # the ufunc np.clip ends in: same loop and bits, without ~3 us of Python per call
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip  # type: ignore[no-redef]


@dataclass(frozen=True)
class MotorSpec:
    """One motor: torque constant ``kt`` (N*m/A, or N/A for the slide), max current (A)."""

    name: str
    kt: float
    max_current: float

    @property
    def max_torque(self) -> float:
        """Saturation torque (N*m) or force (N)."""
        return self.kt * self.max_current


XM430_W350: Final = MotorSpec("XM430-W350", kt=4.1 / 2.3, max_current=2.3)
XL430_W250_SLIDE: Final = MotorSpec("XL430-W250 (finger slide)", kt=1.5 / 1.4, max_current=1.4)
ARM_MOTORS: Final = (XM430_W350,) * 4 + (XL430_W250_SLIDE,)
"""The motors of joint1..joint4, gripper (``bivla.joints.JOINT_NAMES`` order)."""


@dataclass(frozen=True)
class MotorModel:
    """Vectorised current <-> torque map for the 5 motors of an arm."""

    kt: NDArray[np.float64]
    max_current: NDArray[np.float64]
    _min_current: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # -max_current once (negation is exact), not on every call: 4 calls a tick
        object.__setattr__(self, "_min_current", -np.asarray(self.max_current))

    @classmethod
    def omx(cls) -> MotorModel:
        """The OpenManipulator-X motors, in ``JOINT_NAMES`` order."""
        return cls(
            kt=np.array([m.kt for m in ARM_MOTORS]),
            max_current=np.array([m.max_current for m in ARM_MOTORS]),
        )

    @property
    def max_torque(self) -> NDArray[np.float64]:
        """(5,) saturation torque (N*m; N for the gripper)."""
        return self.kt * self.max_current

    def saturate_current(self, current: NDArray[np.float64]) -> NDArray[np.float64]:
        """(5,) current (A) clipped to +-max_current."""
        return _clip(np.asarray(current), self._min_current, self.max_current)

    def torque(self, current: NDArray[np.float64]) -> NDArray[np.float64]:
        """(5,) torque (N*m; N) produced by the commanded ``current`` (5,) (A), saturated."""
        return self.kt * self.saturate_current(np.asarray(current, dtype=np.float64))

    def current(self, torque: NDArray[np.float64]) -> NDArray[np.float64]:
        """(5,) current (A) to command for ``torque`` (5,) (N*m; N), saturated."""
        return self.saturate_current(np.asarray(torque, dtype=np.float64) / self.kt)
