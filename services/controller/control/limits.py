"""Limits enforced every tick: clamp what is out of range and say why (the caller latches fault).

Arrays are ``(5,)`` (one arm) or ``(2, 5)`` (leader row 0, follower row 1), in
:data:`bivla.joints.JOINT_NAMES` order. A returned reason is a one-line string naming the
quantity, the joint and the value; ``None`` means everything was in range.

* References (the autonomous leader angle/velocity/torque): NaN or inf becomes the fallback
  (the follower's measured angle, zero velocity, zero torque); values past the joint range,
  ``velocity_max`` or ``torque_max`` are clipped to it.
* Measurements: a non-finite angle, an angle past the range by more than ``angle_margin`` or a
  speed past ``velocity_max``.
* Currents: always clipped to ``+-current_limit`` (NaN -> 0 A); a request that stays past the
  limit for ``saturation_fault_s``, or a non-finite request, is reported.
"""

from __future__ import annotations

import numpy as np

from bivla.joints import ARMS, JOINT_NAMES
from services.controller.control.config import ControllerConfig
from services.controller.control.fastops import all_true, clip, in_range, within
from services.controller.control.filters import FloatArray


def _first_bad(mask: np.ndarray) -> tuple[int, str]:
    """Flat index of the first True and where it is: ``"joint3"`` or ``"joint3 (follower)"``."""
    i = int(np.flatnonzero(mask)[0])
    joint = JOINT_NAMES[i % len(JOINT_NAMES)]
    return i, joint if mask.ndim == 1 else f"{joint} ({ARMS[i // len(JOINT_NAMES)]})"


def _clip_named(
    name: str, value: FloatArray, lo: FloatArray, hi: FloatArray, fallback: FloatArray
) -> tuple[FloatArray, str | None]:
    """Replace non-finite elements by ``fallback`` and clip to ``[lo, hi]`` (same shapes or
    broadcastable); the reason names the first offending element."""
    if in_range(value, lo, hi):  # NaN fails both comparisons
        return value, None
    finite = np.isfinite(value)
    if not finite.all():
        i, where = _first_bad(~finite)
        reason = f"{name} of {where} is not finite ({float(value.flat[i])})"
        value = np.where(finite, value, fallback)
    else:
        i, where = _first_bad((value < lo) | (value > hi))
        lo_i, hi_i = (
            np.broadcast_to(lo, value.shape).flat[i],
            np.broadcast_to(hi, value.shape).flat[i],
        )
        reason = (
            f"{name} of {where} out of range: {value.flat[i]:.6g} not in [{lo_i:.6g}, {hi_i:.6g}]"
        )
    return clip(value, lo, hi), reason


class LimitGuard:
    """Clamps references and currents and checks measurements against one config's limits."""

    def __init__(self, config: ControllerConfig) -> None:
        lim = config.limits
        self.angle_min = np.asarray(lim.angle_min, dtype=np.float64)
        self.angle_max = np.asarray(lim.angle_max, dtype=np.float64)
        margin = np.asarray(lim.angle_margin, dtype=np.float64)
        pair = (2, 1)  # the (2, 5) checks run against (2, 5) limits: no broadcasting, faster
        self._measured_lo = np.tile(self.angle_min - margin, pair)
        self._measured_hi = np.tile(self.angle_max + margin, pair)
        self.velocity_max = np.asarray(lim.velocity_max, dtype=np.float64)
        self.torque_max = np.asarray(lim.torque_max, dtype=np.float64)
        self.current_max = np.asarray(config.motor.current_limit, dtype=np.float64)
        self._velocity_max2 = np.tile(self.velocity_max, pair)
        self._current_max2 = np.tile(self.current_max, pair)
        # Negated once, not per tick (negation is exact: the same bounds as before).
        self._velocity_min, self._torque_min = -self.velocity_max, -self.torque_max
        self._velocity_min2, self._current_min = -self._velocity_max2, -self.current_max
        self._zero = np.zeros_like(self.velocity_max)
        self._reference_lo = np.stack((self.angle_min, self._velocity_min, self._torque_min))
        self._reference_hi = np.stack((self.angle_max, self.velocity_max, self.torque_max))
        self._sat_ticks_max = max(1, round(lim.saturation_fault_s / config.dt))
        self._sat_ticks = np.zeros((2, len(JOINT_NAMES)), dtype=np.int64)
        self._saturated = False

    def clamp_reference(
        self, angle: FloatArray, velocity: FloatArray, torque: FloatArray, fallback: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, str | None]:
        """Clamp an external leader reference ``(5,)`` each; ``fallback`` is the safe angle."""
        zero = self._zero
        a, ra = _clip_named("reference angle", angle, self.angle_min, self.angle_max, fallback)
        v, rv = _clip_named(
            "reference velocity", velocity, self._velocity_min, self.velocity_max, zero
        )
        t, rt = _clip_named("reference torque", torque, self._torque_min, self.torque_max, zero)
        return a, v, t, ra or rv or rt

    def reference_in_range(self, reference: FloatArray) -> bool:
        """Whether :meth:`clamp_reference` would leave a reference ``(3, 5)`` (rows angle,
        velocity, torque) as it is, with no reason: one check instead of three."""
        return in_range(reference, self._reference_lo, self._reference_hi)

    def clamp_angle(self, angle: FloatArray) -> FloatArray:
        """Clip angles to the joint range (keeps a reference inside the workspace)."""
        return clip(angle, self.angle_min, self.angle_max)

    def check_measured(self, angle: FloatArray, velocity: FloatArray) -> str | None:
        """Reason when a measured angle or speed ``(2, 5)`` breaches its limit, else ``None``."""
        lo, hi = self._measured_lo, self._measured_hi
        if in_range(angle, lo, hi) and within(velocity, self._velocity_max2):
            return None  # the common case, checked at once; the reasons below
        _, reason = _clip_named("measured angle", angle, lo, hi, angle)
        if reason is not None:
            return reason
        _, reason = _clip_named(
            "measured velocity", velocity, self._velocity_min2, self._velocity_max2, velocity
        )
        return reason

    def saturate_current(self, current: FloatArray) -> tuple[FloatArray, str | None]:
        """Clip a ``(2, 5)`` current request to the limit; reason on NaN or long saturation."""
        if within(current, self._current_max2):  # NaN counts as over
            if self._saturated:
                self._sat_ticks[...] = 0
                self._saturated = False
            return current, None
        over = ~(np.abs(current) <= self._current_max2)
        finite = np.isfinite(current)
        if not all_true(finite):
            _, where = _first_bad(~finite)
            out = clip(np.where(finite, current, 0.0), self._current_min, self.current_max)
            return out, f"current of {where} is not finite"
        self._saturated = True
        self._sat_ticks = np.where(over, self._sat_ticks + 1, 0)
        out = clip(current, self._current_min, self.current_max)
        if (self._sat_ticks >= self._sat_ticks_max).any():
            _, where = _first_bad(self._sat_ticks >= self._sat_ticks_max)
            ticks = int(self._sat_ticks.max())
            return out, f"current of {where} saturated for {ticks} ticks"
        return out, None

    def reset(self) -> None:
        """Forget the saturation history."""
        self._sat_ticks[...] = 0
        self._saturated = False
