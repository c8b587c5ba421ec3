"""Build a task's MuJoCo model: the workcell scene, two arms and the task's spots and balls.

``scene.xml`` holds the table, lights and cameras; ``robot.xml`` one OpenManipulator-X. The
follower is attached at the ``follower_mount`` frame with prefix ``follower/``; the leader at
``leader_mount`` with prefix ``leader/``, its geoms made non-colliding (contype = conaffinity = 0)
and hidden from every camera (geom group 5). Spots and balls come from a
:class:`~services.simulator.layout.Layout`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Final

import mujoco

from services.simulator.layout import (
    BALL_MASS,
    BALL_RADIUS,
    TARGET_INNER_RADIUS,
    TARGET_RIM_HEIGHT,
    Layout,
    Spot,
)

ASSET_DIR: Final = Path(__file__).parent / "assets" / "open_manipulator_x"
ROBOT_XML: Final = ASSET_DIR / "robot.xml"
SCENE_XML: Final = ASSET_DIR / "scene.xml"
FOLLOWER_PREFIX: Final = "follower/"
LEADER_PREFIX: Final = "leader/"
HIDDEN_GROUP: Final = 5
"""Geom group of the leader: not rendered by the default visualisation options."""
BALL_CONTACT: Final = {"condim": 6, "friction": (1.0, 0.005, 0.0001)}
RIM_SEGMENTS: Final = 12
RIM_THICKNESS: Final = 0.004


def build_spec(layout: Layout) -> mujoco.MjSpec:
    """The :class:`mujoco.MjSpec` of the workcell for ``layout`` (not yet compiled)."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    _attach_arm(spec, "follower_mount", FOLLOWER_PREFIX, leader=False)
    _attach_arm(spec, "leader_mount", LEADER_PREFIX, leader=True)
    for spot in layout.spots:
        _add_spot(spec, spot)
    for index, name in enumerate(layout.balls):
        _add_ball(spec, name, pos=(0.35, -0.3 + 0.06 * index, BALL_RADIUS))
    return spec


def build_model(layout: Layout) -> mujoco.MjModel:
    """Compile the workcell for ``layout``."""
    return build_spec(layout).compile()


def _attach_arm(spec: mujoco.MjSpec, mount: str, prefix: str, *, leader: bool) -> None:
    robot = mujoco.MjSpec.from_file(str(ROBOT_XML))
    if leader:
        for geom in robot.geoms:
            geom.contype = 0
            geom.conaffinity = 0
            geom.group = HIDDEN_GROUP
    spec.attach(robot, prefix=prefix, frame=spec.frame(mount))


def _add_spot(spec: mujoco.MjSpec, spot: Spot) -> None:
    x, y = spot.xy
    body = spec.worldbody.add_body(name=f"spot/{spot.name}", pos=[x, y, 0.0])
    color = [0.2, 0.45, 0.85, 1.0] if spot.kind == "target" else [0.55, 0.55, 0.55, 1.0]
    body.add_geom(
        name=f"spot/{spot.name}/mark",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[TARGET_INNER_RADIUS, 0.0005, 0],
        pos=[0, 0, 0.0005],
        rgba=color,
        contype=0,
        conaffinity=0,
    )
    if spot.kind == "target":
        _add_rim(body, spot.name)


def _add_rim(body: mujoco.MjsBody, name: str) -> None:
    """A shallow ring of boxes around a target so a released ball stays in it."""
    radius = TARGET_INNER_RADIUS + RIM_THICKNESS / 2
    half_len = radius * math.tan(math.pi / RIM_SEGMENTS) + RIM_THICKNESS / 2
    for k in range(RIM_SEGMENTS):
        angle = 2 * math.pi * k / RIM_SEGMENTS
        body.add_geom(
            name=f"spot/{name}/rim{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[RIM_THICKNESS / 2, half_len, TARGET_RIM_HEIGHT / 2],
            pos=[radius * math.cos(angle), radius * math.sin(angle), TARGET_RIM_HEIGHT / 2],
            quat=[math.cos(angle / 2), 0, 0, math.sin(angle / 2)],
            rgba=[0.15, 0.3, 0.7, 1.0],
            contype=1,
            conaffinity=1,
            condim=3,
        )


def _add_ball(spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float]) -> None:
    body = spec.worldbody.add_body(name=name, pos=list(pos))
    body.add_freejoint(name=name)
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[BALL_RADIUS, 0, 0],
        mass=BALL_MASS,
        rgba=[0.9, 0.25, 0.1, 1.0],
        contype=1,
        conaffinity=3,
        condim=BALL_CONTACT["condim"],
        friction=list(BALL_CONTACT["friction"]),
        solref=[0.005, 1.0],
        solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
    )
