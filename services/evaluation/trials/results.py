"""A trial's spec and its result: what a worker is given and sends back, as JSON (never
pickled). Times: sim seconds since the episode started unless said otherwise (``wall_s``:
wall clock)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TrialSpec:
    """One trial: the scene (``condition``, ``seed``), the instruction given, and where to
    write its video (``None``: no video)."""

    condition: str
    seed: int
    instruction: str
    video: str | None = None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialSpec:
        return cls(
            str(data["condition"]), int(data["seed"]), str(data["instruction"]), data.get("video")
        )


def deal(specs: Sequence[TrialSpec], count: int) -> list[list[TrialSpec]]:
    """Split ``specs`` round robin over at most ``count`` non-empty lists."""
    count = max(1, min(count, len(specs)))
    return [list(specs[i::count]) for i in range(count)]


@dataclass
class Trajectory:
    """Joint angles (rad; m for the gripper) at ``t`` (s): ``follower`` and ``leader`` (T, 5)."""

    t: list[float] = field(default_factory=list)
    follower: list[list[float]] = field(default_factory=list)
    leader: list[list[float]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"t": self.t, "follower": self.follower, "leader": self.leader}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Trajectory:
        return cls(list(data["t"]), list(data["follower"]), list(data["leader"]))


@dataclass
class TrialResult:
    """What one trial gave.

    Attributes:
        condition, seed, instruction: the trial's spec. outcome: ``success``, ``dropped``,
            ``timeout``, ``fault`` or ``stopped``. phases: phase -> time reached, s.
        duration_s: episode length, sim s. wall_s: wall time of the trial, s.
        watchdog: watchdog reasons, in order. fault: the fault reason ("" if none).
        policy_errors: chunk requests the policy refused. final_ball_xy: where the ball to
            move lay at the end, m. in_target_of: conditions whose target holds it then.
        video: the mp4 written, or ``None``. joints: downsampled joint angles (plots).
        runtime: the inference runtime that answered its chunks (``openvino``, ``torch``; ""
            for a policy without one, e.g. the replay policy). first_lifted: the first ball
            lifted clear of the table (``ball``, a distractor's name) or ``None``.
    """

    condition: str
    seed: int
    instruction: str
    outcome: str
    phases: dict[str, float]
    duration_s: float
    wall_s: float
    watchdog: list[str] = field(default_factory=list)
    fault: str = ""
    policy_errors: int = 0
    final_ball_xy: list[float] = field(default_factory=list)
    in_target_of: list[str] = field(default_factory=list)
    video: str | None = None
    joints: Trajectory | None = None
    runtime: str = ""
    first_lifted: str | None = None

    def to_json(self, with_joints: bool = False) -> dict[str, Any]:
        data = {k: v for k, v in dataclasses.asdict(self).items() if k != "joints"}
        if with_joints and self.joints is not None:
            data["joints"] = self.joints.to_json()
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialResult:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in names and k != "joints"}
        joints = data.get("joints")
        return cls(**values, joints=Trajectory.from_json(joints) if joints else None)
