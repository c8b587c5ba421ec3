"""Nominal friction and gravity models that the reaction-force observer removes.

Both map stacked joint arrays of shape ``(..., 5)`` (angle rad, velocity rad/s) to the load
torque ``(..., 5)`` in N*m (gripper N) that the motor must supply, so that
``J_n * acc = K_t * i - (friction + gravity + external)``.
"""

from __future__ import annotations

from math import cos, sin
from typing import Protocol

import numpy as np

from services.controller.control.config import FrictionConfig, GravityConfig
from services.controller.control.filters import FloatArray


class GravityModel(Protocol):
    """Anything that gives the gravity load of an arm pose."""

    def __call__(self, angle: FloatArray) -> FloatArray:
        """Gravity load, N*m, shape of ``angle`` ``(..., 5)``."""
        ...


class FrictionModel:
    """``coulomb * tanh(v / smoothing) + viscous * v`` per joint.

    ``shape`` is the shape of the velocity arrays it will see (``(5,)`` or ``(2, 5)``); others
    that broadcast work too, only slower.
    """

    def __init__(self, config: FrictionConfig, shape: tuple[int, ...] = (5,)) -> None:
        def full(values: tuple[float, ...]) -> FloatArray:  # same shape as the input: fast
            return np.broadcast_to(np.asarray(values, dtype=np.float64), shape).copy()

        self._coulomb = full(config.coulomb)
        self._viscous = full(config.viscous)
        self._inv_smooth = 1.0 / full(config.smoothing)
        self._has_viscous = bool(np.any(self._viscous))

    def __call__(self, velocity: FloatArray) -> FloatArray:
        """Friction load, N*m, same shape as ``velocity`` ``(..., 5)``."""
        coulomb = self._coulomb * np.tanh(velocity * self._inv_smooth)
        return coulomb + self._viscous * velocity if self._has_viscous else coulomb


class PlanarGravity:
    """Gravity load of joints 2-4 of a serial arm whose pitch axes are horizontal.

    With cumulative angles ``phi_k`` and every point in the arm's vertical plane, the load on
    joint ``j`` is ``-g * sum_{i moved by j} m_i * (x_i - x_j)`` (``x`` horizontal along the arm),
    the derivative of the potential energy. Joint 1 (vertical axis) and the gripper slide
    (horizontal) carry no gravity load.
    """

    def __init__(self, config: GravityConfig) -> None:
        (self._o3x, self._o3z), (self._o4x, self._o4z) = config.link_origin
        self._com = tuple(tuple(float(v) for v in c) for c in config.com)
        g = float(config.gravity)
        self._wm = tuple(g * float(m) for m in config.mass)

    def __call__(self, angle: FloatArray) -> FloatArray:
        """Gravity load, N*m, shape ``(..., 5)`` for ``angle`` of shape ``(..., 5)``."""
        angle = np.asarray(angle, dtype=np.float64)
        if angle.shape == (2, 5):  # the controller's pair, every tick: no reshapes, no loop
            (_, l2, l3, l4, _), (_, f2, f3, f4, _) = angle.tolist()
            (l2, l3, l4), (f2, f3, f4) = self._one(l2, l3, l4), self._one(f2, f3, f4)
            return np.array(((0.0, l2, l3, l4, 0.0), (0.0, f2, f3, f4, 0.0)))
        shape = np.shape(angle)
        rows = angle.reshape(-1, 5).tolist()
        loads = [(0.0, *self._one(q[1], q[2], q[3]), 0.0) for q in rows]
        return np.array(loads, dtype=np.float64).reshape(shape)

    def _one(self, q2: float, q3: float, q4: float) -> tuple[float, float, float]:
        """Loads of joints 2, 3, 4 (plain floats: ~10x faster than numpy for 3 values)."""
        (c2x, c2z), (c3x, c3z), (c4x, c4z) = self._com
        w2, w3, w4 = self._wm
        p2, p3 = q2 + q3, q2 + q3 + q4
        c_2, s_2, c_3, s_3, c_4, s_4 = cos(q2), sin(q2), cos(p2), sin(p2), cos(p3), sin(p3)
        x3 = c_2 * self._o3x + s_2 * self._o3z  # joint 3 from joint 2
        d4 = c_3 * self._o4x + s_3 * self._o4z  # joint 4 from joint 3
        xc2 = c_2 * c2x + s_2 * c2z  # COM offsets from their own joint
        xc3 = c_3 * c3x + s_3 * c3z
        xc4 = c_4 * c4x + s_4 * c4z
        t4 = -w4 * xc4
        t3 = t4 - w3 * xc3 - w4 * d4
        t2 = -(w2 * xc2 + w3 * (x3 + xc3) + w4 * (x3 + d4 + xc4))
        return t2, t3, t4


class NoGravity:
    """A gravity model for a plant without gravity (tests, horizontal arms)."""

    def __call__(self, angle: FloatArray) -> FloatArray:
        return np.zeros(np.shape(angle), dtype=np.float64)
