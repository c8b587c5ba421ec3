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
        # The DOB and the RFOB are one low-pass over a stacked state ``(2, ...)`` (row 0 the
        # DOB, row 1 the RFOB): each numpy call then does both, element by element as before.
        pair = (2, *angle.shape)
        cutoff = np.stack((full(obs.dob_cutoff), full(obs.rfob_cutoff)))
        self._filters = LowPass(cutoff, config.dt, np.zeros(pair))
        self._g = np.stack((self._gd, self._gr))  # g * J_n of each observer
        self._gv = np.zeros(pair)  # g * J_n * v of each, this tick
        self._u = np.zeros(pair)  # the filters' inputs, this tick
        self._out = np.zeros(pair)  # (disturbance, reaction): the filtered minus g * J_n * v
        self._gv_rows, self._u_rows = tuple(self._gv), tuple(self._u)
        self.velocity: FloatArray = self._vel.v
        self.disturbance: FloatArray = self._out[0]
        self.reaction: FloatArray = self._out[1]
        self.reset(angle, np.zeros_like(angle))

    def reset(self, angle: FloatArray, current: FloatArray) -> None:
        """Restart at rest at ``angle`` with ``current`` (A) holding the arm (steady state)."""
        self._vel.reset(angle)
        tau = self._kt * current
        dob, rfob = self._filters.y
        dob[...] = tau
        rfob[...] = tau - self._gravity(angle) - self._friction(np.zeros_like(angle))
        self.disturbance[...] = tau
        self.reaction[...] = rfob

    def update(self, angle: FloatArray, current: FloatArray) -> None:
        """Advance one tick with new angles ``(..., 5)`` and the current applied meanwhile (A).

        Updates :attr:`velocity` (rad/s), :attr:`disturbance` and :attr:`reaction` (N*m).
        """
        v = self._vel.update(angle)
        tau_m = self._kt * current
        (gdv, grv), (u_dob, u_rfob) = self._gv_rows, self._u_rows
        np.multiply(self._g, v, out=self._gv)  # gdv and grv at once
        np.add(tau_m, gdv, out=u_dob)
        load = self._friction(v) + self._gravity(angle)
        np.subtract(tau_m, load, out=u_rfob)  # tau_m - load + grv
        u_rfob += grv
        np.subtract(self._filters.update(self._u), self._gv, out=self._out)
