"""The scripted operator: a simulated hand that pushes the *leader* along a planned motion.

The hand is an impedance toward a joint trajectory (the workcell planner's pick-and-place plan):
``tau_h = K_h (q_plan - q_l) + B_h (dq_plan - dq_l)``, clipped to what a hand gives. It never
touches the follower: the follower does the task through the bilateral loop, and what the
follower touches pushes back on the hand through the leader. Per seed the hand differs a little
(stiffness and damping +-15%); timing and pose variation come with the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from services.controller.control.filters import FloatArray
from services.controller.control.loop import BilateralLoop


class Trajectory(Protocol):
    """A planned motion: angles and velocities ``(5,)`` at time ``t`` s."""

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]: ...


class HandPlant(Protocol):
    """What the hand acts on: the leader's true state and an external torque on its joints."""

    def read_angles(self) -> FloatArray: ...

    def read_velocities(self) -> FloatArray: ...

    def apply_hand(self, torque: FloatArray) -> None: ...


@dataclass(frozen=True)
class HandConfig:
    """The operator's arm as an impedance, per joint (gripper: N/m, N*s/m, N).

    Attributes:
        stiffness: N*m/rad.
        damping: N*m*s/rad.
        max_torque: what a hand applies at most, N*m.
        spread: relative per-seed variation of stiffness and damping (0.15 = +-15%).
    """

    stiffness: tuple[float, ...] = (20.0, 20.0, 20.0, 20.0, 60.0)
    damping: tuple[float, ...] = (1.5, 1.5, 1.5, 1.5, 5.0)
    max_torque: tuple[float, ...] = (3.0, 3.0, 3.0, 3.0, 1.0)
    spread: float = 0.15


class ScriptedOperator:
    """A tick hook that applies the hand torque to the leader each period.

    Args:
        plan: the motion to follow (time 0 = when the operator starts).
        plant: the simulated pair (true leader state and hand torque input).
        config: the hand's impedance.
        seed: per-demonstration variation of the impedance.
        start_time: loop time (s) at which the plan's time 0 is.
    """

    def __init__(
        self,
        plan: Trajectory,
        plant: HandPlant,
        config: HandConfig | None = None,
        seed: int = 0,
        start_time: float = 0.0,
    ) -> None:
        cfg = config or HandConfig()
        rng = np.random.default_rng([seed, 11])
        scale = 1.0 + rng.uniform(-cfg.spread, cfg.spread, size=2)
        self.plan, self.plant = plan, plant
        self.stiffness = np.asarray(cfg.stiffness) * scale[0]
        self.damping = np.asarray(cfg.damping) * scale[1]
        self.max_torque = np.asarray(cfg.max_torque, dtype=np.float64)
        self.start_time = start_time
        self.torque: FloatArray = np.zeros(5)

    def hand_torque(self, t: float) -> FloatArray:
        """The hand torque ``(5,)`` at plan time ``t`` for the leader's present state."""
        q_ref, dq_ref = self.plan.sample(t)
        q = self.plant.read_angles()[0]
        dq = self.plant.read_velocities()[0]
        tau = self.stiffness * (q_ref - q) + self.damping * (dq_ref - dq)
        return np.clip(tau, -self.max_torque, self.max_torque)

    def __call__(self, loop: BilateralLoop) -> None:
        self.torque = self.hand_torque(loop.time - self.start_time)
        self.plant.apply_hand(self.torque)
