"""The paper's three tasks as dm_control-style task objects, selected by name.

A task knows its scene :class:`~services.simulator.layout.Layout` and builds its
:class:`~services.simulator.workcell.Workcell` from it, its conditions (``up``, ``down``), the
operator instruction of each condition, its time limit, and how to reset a workcell for a
condition and a seed (small random offsets of the balls and of the arms' start pose).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Final

import numpy as np
from numpy.typing import NDArray

from services.simulator.errors import UnknownConditionError, UnknownTaskError
from services.simulator.kinematics import inverse
from services.simulator.layout import (
    BALL_RADIUS,
    DISTRACTOR_SPOT_XY,
    TARGET_INNER_RADIUS,
    THREE_BALL,
    TWO_SOURCE,
    TWO_TARGET,
    Layout,
    Spot,
)
from services.simulator.workcell import Workcell

CONDITIONS: Final = ("up", "down")
HOME: Final = np.array([*inverse(np.array([0.14, 0.0, 0.16]), 1.2), 0.0])
"""(5,) nominal start pose: TCP 16 cm above the table in front of the base, gripper half open."""
BALL_JITTER: Final = 0.008
"""Max random ball offset from its spot centre (m)."""
POSE_JITTER: Final = 0.05
"""Max random offset of joints 1-4 from :data:`HOME` (rad)."""


@dataclass(frozen=True)
class Episode:
    """What a reset produced: the ball to move starts at ``source_xy`` and belongs at
    ``target_xy`` (m); the arms start at ``start_angles`` (5,)."""

    task: str
    condition: str
    seed: int
    instruction: str
    source_xy: tuple[float, float]
    target_xy: tuple[float, float]
    start_angles: NDArray[np.float64]
    time_limit: float


class Task(ABC):
    """A pick-and-place task with conditions ``up``/``down``."""

    name: ClassVar[str]
    layout: ClassVar[Layout]
    conditions: ClassVar[tuple[str, ...]] = CONDITIONS
    time_limit: ClassVar[float] = 20.0
    verb: ClassVar[str]

    def instruction(self, condition: str) -> str:
        """The operator's words for ``condition`` (the paper's instruction strings)."""
        self._check(condition)
        return f"{self.verb} ball {condition}ward"

    @abstractmethod
    def source(self, condition: str) -> Spot:
        """Where the ball to move starts."""

    @abstractmethod
    def target(self, condition: str) -> Spot:
        """Where it must be placed."""

    def targets_holding(self, xy: Sequence[float]) -> list[str]:
        """The conditions whose target circle (inner radius) holds the point ``xy`` (m, world
        frame): where a ball ended up, in the task's own words."""
        point = np.asarray(xy[:2], dtype=float)
        return [
            c
            for c in self.conditions
            if np.linalg.norm(point - np.asarray(self.target(c).xy)) < TARGET_INNER_RADIUS
        ]

    def distractors(self, condition: str) -> tuple[tuple[float, float], ...]:
        """Spot centres (m) of the other balls, in ``layout.balls[1:]`` order."""
        del condition
        return ()

    def build_workcell(self) -> Workcell:
        """A new workcell of this task's scene (its :attr:`layout`); the physics knows no task,
        as dm_control's ``Physics`` does not."""
        return Workcell.for_layout(self.layout)

    def reset(self, workcell: Workcell, condition: str, seed: int) -> Episode:
        """Reset ``workcell`` for ``condition``: balls on their spots, both arms at a start pose
        near :data:`HOME`, all randomised by ``seed``."""
        self._check(condition)
        rng = np.random.default_rng(seed)
        workcell.reset()
        centres = [self.source(condition).xy, *self.distractors(condition)]
        placed = [_jitter(rng, xy) for xy in centres]
        for name, xy in zip(workcell.ball_names(), placed, strict=True):
            workcell.set_ball(name, np.array([*xy, BALL_RADIUS]))
        start = HOME.copy()
        start[:4] += rng.uniform(-POSE_JITTER, POSE_JITTER, size=4)
        workcell.follower.set_state(start)
        workcell.leader.set_state(start)
        workcell.forward()
        return Episode(
            self.name,
            condition,
            seed,
            self.instruction(condition),
            placed[0],
            self.target(condition).xy,
            start,
            self.time_limit,
        )

    def _check(self, condition: str) -> None:
        if condition not in self.conditions:
            known = list(self.conditions)
            raise UnknownConditionError(
                f"task {self.name!r} has no condition {condition!r}; known: {known}"
            )


def _jitter(rng: np.random.Generator, xy: tuple[float, float]) -> tuple[float, float]:
    radius = BALL_JITTER * np.sqrt(rng.uniform())
    angle = rng.uniform(0.0, 2 * np.pi)
    return (float(xy[0] + radius * np.cos(angle)), float(xy[1] + radius * np.sin(angle)))


class TwoTarget(Task):
    """Language-disambiguable: fixed source, the instruction picks the Up or Down target."""

    name = "two-target"
    layout = TWO_TARGET
    verb = "put"

    def source(self, condition: str) -> Spot:
        self._check(condition)
        return self.layout.spot("source")

    def target(self, condition: str) -> Spot:
        self._check(condition)
        return self.layout.spot(f"target_{condition}")


class TwoSource(Task):
    """Vision-disambiguable: the ball lies at the Up or Down source; fixed target."""

    name = "two-source"
    layout = TWO_SOURCE
    verb = "pick"

    def source(self, condition: str) -> Spot:
        self._check(condition)
        return self.layout.spot(f"source_{condition}")

    def target(self, condition: str) -> Spot:
        self._check(condition)
        return self.layout.spot("target")


class ThreeBall(TwoSource):
    """Two-Source with distractors: a ball on the other source and one beyond the target,
    so the image alone no longer says which ball to take."""

    name = "three-ball"
    layout = THREE_BALL

    def distractors(self, condition: str) -> tuple[tuple[float, float], ...]:
        other = "down" if condition == "up" else "up"
        return (self.layout.spot(f"source_{other}").xy, DISTRACTOR_SPOT_XY)


TASKS: Final[dict[str, type[Task]]] = {t.name: t for t in (TwoTarget, TwoSource, ThreeBall)}
"""Task registry: name -> class."""


def make_task(name: str) -> Task:
    """The task called ``name``; :class:`UnknownTaskError` naming the known tasks otherwise."""
    try:
        return TASKS[name]()
    except KeyError:
        raise UnknownTaskError(f"unknown task {name!r}; known: {sorted(TASKS)}") from None
