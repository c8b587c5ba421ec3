"""Discrete first-order filters used by the observers, vectorised over any array shape.

Both are discretised with the backward-Euler rule ``s = (1 - z^-1) / T``, which is stable for
every cut-off and period, and start from a caller-given initial state (no start-up transient).
Coefficients are stored at the state's full shape: numpy broadcasting a ``(5,)`` vector over a
``(2, 5)`` array costs ~5x a same-shape operation, which matters at 1 kHz.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class LowPass:
    """``y = g / (s + g) * u`` per element.

    Args:
        cutoff: cut-off ``g``, rad/s, any shape broadcastable with the signal.
        dt: sample period ``T``, s.
        initial: initial output ``y[-1]`` (sets the shape of the state).
    """

    def __init__(self, cutoff: ArrayLike, dt: float, initial: ArrayLike) -> None:
        self.y: FloatArray = np.array(initial, dtype=np.float64)
        gt = np.broadcast_to(np.asarray(cutoff, dtype=np.float64) * dt, self.y.shape)
        self._a = 1.0 / (1.0 + gt)
        self._b = gt / (1.0 + gt)

    def reset(self, value: ArrayLike) -> None:
        """Set the state to ``value`` (same shape as the initial state)."""
        self.y[...] = value

    def update(self, u: FloatArray) -> FloatArray:
        """Advance one sample with input ``u``; return the new output (the internal array)."""
        self.y *= self._a
        self.y += self._b * u
        return self.y


class PseudoDifferentiator:
    """Velocity from encoder angles: ``v = g * s / (s + g) * theta`` per element.

    Args:
        cutoff: cut-off ``g_v``, rad/s.
        dt: sample period, s.
        initial_angle: the first angle, rad (or m); the velocity starts at 0.
    """

    def __init__(self, cutoff: ArrayLike, dt: float, initial_angle: ArrayLike) -> None:
        self._last: FloatArray = np.array(initial_angle, dtype=np.float64)
        g = np.broadcast_to(np.asarray(cutoff, dtype=np.float64), self._last.shape)
        self._a = 1.0 / (1.0 + g * dt)
        self._b = g * self._a
        self.v: FloatArray = np.zeros_like(self._last)

    def reset(self, angle: ArrayLike) -> None:
        """Restart at rest at ``angle``."""
        self._last[...] = angle
        self.v[...] = 0.0

    def update(self, angle: FloatArray) -> FloatArray:
        """Advance with a new angle sample; return the velocity estimate (internal array), rad/s."""
        self.v *= self._a
        self.v += self._b * (angle - self._last)
        self._last[...] = angle
        return self.v
