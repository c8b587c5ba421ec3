"""A synthetic 5-joint plant for observer and law tests (no simulator).

Per joint: ``J * acc = K_t * i - load(angle, velocity) + tau_applied``, integrated with 10
semi-implicit Euler substeps per control period. Vectorised over any leading shape.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Load = Callable[[np.ndarray, np.ndarray], np.ndarray]


class SyntheticPlant:
    def __init__(
        self,
        inertia: np.ndarray,
        kt: np.ndarray,
        angle: np.ndarray,
        load: Load | None = None,
        dt: float = 0.001,
        substeps: int = 10,
    ) -> None:
        self.inertia, self.kt = np.asarray(inertia, float), np.asarray(kt, float)
        self.angle = np.array(angle, dtype=float)
        self.velocity = np.zeros_like(self.angle)
        self.load = load or (lambda q, v: np.zeros_like(q))
        self.applied = np.zeros_like(self.angle)
        self.h = dt / substeps
        self.substeps = substeps

    def step(self, current: np.ndarray) -> None:
        for _ in range(self.substeps):
            tau = self.kt * current - self.load(self.angle, self.velocity) + self.applied
            self.velocity += self.h * tau / self.inertia
            self.angle += self.h * self.velocity
