"""Disturbance observer (DOB) and reaction-force observer (RFOB), from current and angle only.

Joint model (per joint, nominal): ``J_n * acc = K_t * i - tau_dis``. With the velocity ``v`` from
pseudo-differentiation of the encoder angle:

* DOB: ``tau_dis = g / (s + g) * (K_t * i + g * J_n * v) - g * J_n * v`` -- everything that is
  not the nominal inertia: gravity, friction, inertia error, contact and hand torques.
* RFOB: the same with ``K_t * i - friction(v) - gravity(angle)`` and its own cut-off, which
  leaves the *reaction* torque ``tau_ext``: the torque the arm exerts on what touches it (a hand
  pushing a joint in +direction gives a negative ``tau_ext``).

``i`` is the current applied during the period that produced the new angle (the previous
command, after saturation). Arrays are ``(..., 5)``: one arm ``(5,)`` or both stacked ``(2, 5)``.
"""

from __future__ import annotations

import numpy as np

from services.controller.control.config import ControllerConfig
from services.controller.control.filters import FloatArray, LowPass, PseudoDifferentiator
from services.controller.control.models import FrictionModel, GravityModel


class Observers:
    """Velocity, DOB and RFOB of one or more arms, advanced together once per tick.

    Args:
        config: the controller config (nominal inertia, torque constant, cut-offs, friction).
        gravity: the nominal gravity model the RFOB removes.
        angle: the initial encoder angles, ``(..., 5)`` rad; the arm is assumed at rest.
    """

    def __init__(self, config: ControllerConfig, gravity: GravityModel, angle: FloatArray) -> None:
        angle = np.array(angle, dtype=np.float64)
        obs, motor = config.observer, config.motor

        def full(values: tuple[float, ...]) -> np.ndarray:  # same shape as the state: fast
            return np.broadcast_to(np.asarray(values, dtype=np.float64), angle.shape).copy()

        self._jn = full(motor.inertia)
        self._kt = full(motor.torque_constant)
        self._gd = full(obs.dob_cutoff) * self._jn
        self._gr = full(obs.rfob_cutoff) * self._jn
        self._friction = FrictionModel(config.friction, angle.shape)
        self._gravity = gravity
        self._vel = PseudoDifferentiator(obs.velocity_cutoff, config.dt, angle)
        self._dob = LowPass(obs.dob_cutoff, config.dt, np.zeros_like(angle))
        self._rfob = LowPass(obs.rfob_cutoff, config.dt, np.zeros_like(angle))
        self.velocity: FloatArray = self._vel.v
        self.disturbance: FloatArray = np.zeros_like(angle)
        self.reaction: FloatArray = np.zeros_like(angle)
        self.reset(angle, np.zeros_like(angle))

    def reset(self, angle: FloatArray, current: FloatArray) -> None:
        """Restart at rest at ``angle`` with ``current`` (A) holding the arm (steady state)."""
        self._vel.reset(angle)
        tau = self._kt * current
        self._dob.reset(tau)
        self._rfob.reset(tau - self._gravity(angle) - self._friction(np.zeros_like(angle)))
        self.disturbance[...] = tau
        self.reaction[...] = self._rfob.y

    def update(self, angle: FloatArray, current: FloatArray) -> None:
        """Advance one tick with new angles ``(..., 5)`` and the current applied meanwhile (A).

        Updates :attr:`velocity` (rad/s), :attr:`disturbance` and :attr:`reaction` (N*m).
        """
        v = self._vel.update(angle)
        tau_m = self._kt * current
        gdv = self._gd * v
        # out=: the same subtraction, written in place (no temporary and copy per tick)
        np.subtract(self._dob.update(tau_m + gdv), gdv, out=self.disturbance)
        grv = self._gr * v
        load = self._friction(v) + self._gravity(angle)
        np.subtract(self._rfob.update(tau_m - load + grv), grv, out=self.reaction)
