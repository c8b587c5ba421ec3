"""Workcell layouts: where the spots and balls of a task's scene are.

World frame: origin at the follower base on the table top (z = 0), +x forward, z up. The overhead
camera's image "up" is world +y, so an *Up* spot has y > 0 and a *Down* spot y < 0. Positions are
in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

BALL_RADIUS: Final = 0.02
"""Ball radius (m)."""
BALL_MASS: Final = 0.02
"""Ball mass (kg): a light rubber ball the XL430 gripper holds by friction."""
TARGET_INNER_RADIUS: Final = 0.035
"""Inner radius of a target's rim (m); the judge's target area is this disc."""
TARGET_RIM_HEIGHT: Final = 0.008
"""Height of a target's rim (m): shallow, so a released ball stays but the fingers clear it."""

SpotKind = Literal["source", "target"]


@dataclass(frozen=True)
class Spot:
    """A marked place on the table: ``name`` (e.g. ``"source_up"``), ``kind``, centre ``xy`` (m)."""

    name: str
    kind: SpotKind
    xy: tuple[float, float]


@dataclass(frozen=True)
class Layout:
    """A task's scene: its spots and the names of its balls (the first is the one to move)."""

    name: str
    spots: tuple[Spot, ...]
    balls: tuple[str, ...] = ("ball",)

    def spot(self, name: str) -> Spot:
        """The spot called ``name``; ``KeyError`` naming the known spots if there is none."""
        for spot in self.spots:
            if spot.name == name:
                return spot
        raise KeyError(f"no spot {name!r} in layout {self.name!r}: {[s.name for s in self.spots]}")


TWO_TARGET: Final = Layout(
    name="two-target",
    spots=(
        Spot("source", "source", (0.22, 0.0)),
        Spot("target_up", "target", (0.14, 0.12)),
        Spot("target_down", "target", (0.14, -0.12)),
    ),
)
TWO_SOURCE: Final = Layout(
    name="two-source",
    spots=(
        Spot("source_up", "source", (0.14, 0.12)),
        Spot("source_down", "source", (0.14, -0.12)),
        Spot("target", "target", (0.22, 0.0)),
    ),
)
THREE_BALL: Final = Layout(
    name="three-ball",
    spots=TWO_SOURCE.spots,
    balls=("ball", "distractor1", "distractor2"),
)
DISTRACTOR_SPOT_XY: Final = (0.30, 0.0)
"""Where the three-ball task's second distractor rests (m): beyond the target, off every path."""
