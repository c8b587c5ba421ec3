"""The replay policy: answers chunk queries with a demonstration's leader trajectory.

It is the first client of the policy interface and lets the autonomous path be tested before
any learning exists. A demonstration is a 1 kHz leader record ``(N, 15)`` (angle, velocity,
torque in :data:`bivla.joints.STATE_NAMES` order) with episode times ``(N,)`` s; for an
observation at time ``t`` the chunk holds the leader at ``t + dt, ..., t + k dt`` (linear
interpolation; the last value holds past the end). Pure logic: no zenoh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bivla.errors import BivlaError
from bivla.joints import STATE_DIM
from bivla.messages import ActionChunk, Observation


class DemonstrationError(BivlaError):
    """A demonstration could not be loaded or made."""


@dataclass(frozen=True)
class Demonstration:
    """A leader trajectory. ``times`` (N,) s from the episode start, ``leader`` (N, 15)."""

    times: np.ndarray
    leader: np.ndarray
    name: str

    def __post_init__(self) -> None:
        if self.leader.ndim != 2 or self.leader.shape[1] != STATE_DIM:
            raise DemonstrationError(
                f"leader record must be (N, {STATE_DIM}), got {self.leader.shape}"
            )
        if len(self.times) != len(self.leader) or len(self.times) < 2:
            raise DemonstrationError("a demonstration needs >= 2 samples with one time each")
        if np.any(np.diff(self.times) <= 0):
            raise DemonstrationError("demonstration times must increase")

    def at(self, times: np.ndarray) -> np.ndarray:
        """Leader values ``(len(times), 15)`` at ``times`` (s), interpolated, held at the ends."""
        return np.stack([np.interp(times, self.times, column) for column in self.leader.T], axis=1)

    def save(self, path: Path) -> None:
        """Write as ``.npz`` (plain arrays, loaded without pickle)."""
        np.savez(path, times=self.times, leader=self.leader, name=np.array(self.name))

    @classmethod
    def load(cls, path: Path) -> Demonstration:
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(data["times"], data["leader"], str(data["name"]))
        except (OSError, KeyError, ValueError) as exc:
            raise DemonstrationError(f"cannot read demonstration {path}: {exc}") from None


class ReplayPolicy:
    """Serves a :class:`Demonstration` as action chunks of ``chunk_size`` rows every ``dt``."""

    def __init__(self, demo: Demonstration, chunk_size: int = 50, dt: float = 0.01) -> None:
        if chunk_size < 1 or dt <= 0:
            raise DemonstrationError("chunk_size must be >= 1 and dt > 0")
        self.demo, self.chunk_size, self.dt = demo, chunk_size, dt
        self.model_id = f"replay:{demo.name}"

    def predict(self, observation: Observation) -> ActionChunk:
        start = time.perf_counter()
        times = observation.time + self.dt * np.arange(1, self.chunk_size + 1)
        actions = self.demo.at(times)
        return ActionChunk(
            seq=observation.seq,
            time=observation.time,
            dt=self.dt,
            actions=actions,
            model_id=self.model_id,
            encoder=None,
            inference_ms=(time.perf_counter() - start) * 1e3,
        )
