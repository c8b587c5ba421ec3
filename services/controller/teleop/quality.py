"""Bilateral quality figures of a run, accumulated tick by tick (a loop hook).

* tracking: RMS and max of ``theta_l - theta_f`` per joint over the run, rad (gripper m);
* force: RMS of ``tau_l + tau_f`` per joint over the ticks in contact (the follower touches the
  ball), N*m (gripper N) -- zero for a perfect 4-channel law;
* grasp: peak ``|tau_f|`` and ``|tau_l|`` per joint while the ball is held by both fingers, and
  their means (signed) over the held ticks (the steady squeeze the operator feels).

``contact`` and ``held`` are set from outside (the teleop runner reads the simulator's contacts).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bivla.joints import JOINT_NAMES
from services.controller.control.filters import FloatArray
from services.controller.control.loop import BilateralLoop


@dataclass(frozen=True)
class QualityReport:
    """Figures of one run; arrays ``(5,)`` in joint order."""

    ticks: int
    contact_ticks: int
    position_rms: FloatArray
    position_max: FloatArray
    force_sum_rms: FloatArray
    grasp_peak_follower: FloatArray
    grasp_peak_leader: FloatArray
    held_ticks: int = 0
    grasp_mean_follower: FloatArray | None = None
    grasp_mean_leader: FloatArray | None = None

    def as_dict(self) -> dict[str, Any]:
        def named(a: FloatArray) -> dict[str, float]:
            return {n: float(v) for n, v in zip(JOINT_NAMES, a, strict=True)}

        return {
            "ticks": self.ticks,
            "contact_ticks": self.contact_ticks,
            "position_rms": named(self.position_rms),
            "position_max": named(self.position_max),
            "force_sum_rms": named(self.force_sum_rms),
            "grasp_peak_follower": named(self.grasp_peak_follower),
            "grasp_peak_leader": named(self.grasp_peak_leader),
            "held_ticks": self.held_ticks,
            "grasp_mean_follower": named(_or_zero(self.grasp_mean_follower)),
            "grasp_mean_leader": named(_or_zero(self.grasp_mean_leader)),
        }


def _or_zero(a: FloatArray | None) -> FloatArray:
    return np.zeros(5) if a is None else a


class QualityMeter:
    """Tick hook accumulating the figures from the controller's state."""

    def __init__(self) -> None:
        self.contact = False
        self.held = False
        self._n = self._nc = 0
        self._sq = np.zeros(5)
        self._max = np.zeros(5)
        self._fsq = np.zeros(5)
        self._peak_f = np.zeros(5)
        self._peak_l = np.zeros(5)
        self._nh = 0
        self._sum_f = np.zeros(5)
        self._sum_l = np.zeros(5)

    def __call__(self, loop: BilateralLoop) -> None:
        ctrl = loop.controller
        diff = ctrl.angle[0] - ctrl.angle[1]
        self._sq += diff * diff
        np.maximum(self._max, np.abs(diff), out=self._max)
        self._n += 1
        if self.contact:
            tau = ctrl.torque
            s = tau[0] + tau[1]
            self._fsq += s * s
            self._nc += 1
            if self.held:
                np.maximum(self._peak_f, np.abs(tau[1]), out=self._peak_f)
                np.maximum(self._peak_l, np.abs(tau[0]), out=self._peak_l)
                self._sum_f += tau[1]
                self._sum_l += tau[0]
                self._nh += 1

    def report(self) -> QualityReport:
        n, nc = max(self._n, 1), max(self._nc, 1)
        return QualityReport(
            ticks=self._n,
            contact_ticks=self._nc,
            position_rms=np.sqrt(self._sq / n),
            position_max=self._max.copy(),
            force_sum_rms=np.sqrt(self._fsq / nc),
            grasp_peak_follower=self._peak_f.copy(),
            grasp_peak_leader=self._peak_l.copy(),
            held_ticks=self._nh,
            grasp_mean_follower=self._sum_f / max(self._nh, 1),
            grasp_mean_leader=self._sum_l / max(self._nh, 1),
        )
