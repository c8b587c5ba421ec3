"""``bivla sim check``: compile and step every scene, render both cameras, measure speed."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Final

import mujoco
import numpy as np

from services.simulator import gl
from services.simulator.cameras import CAMERAS, NATIVE_SIZE, Cameras
from services.simulator.errors import SceneError
from services.simulator.scripted import pd_gravity_torque
from services.simulator.tasks import TASKS, make_task
from services.simulator.workcell import Workcell

POLICY_SIZE: Final = (96, 128)
"""Default policy image size (height, width) px (DESIGN section 7's 128x96)."""
STEP_SECONDS: Final = 1.0
SPEED_SECONDS: Final = 2.0
CAMERA_PERIOD_STEPS: Final = 10
"""Render both cameras every 10 physics steps (100 Hz sim time) in the speed test."""


@dataclass(frozen=True)
class CheckOptions:
    """Sizes are (height, width) px; ``frames``: renders per camera to average over."""

    policy_size: tuple[int, int] = POLICY_SIZE
    native_size: tuple[int, int] = NATIVE_SIZE
    frames: int = 30


def hold_step(cell: Workcell, n: int) -> None:
    """Step ``n`` ms with both arms holding their pose (PD + gravity compensation)."""
    targets = (cell.follower.angles(), cell.leader.angles())
    zero = np.zeros(5)
    for _ in range(n):
        for arm, target in zip((cell.follower, cell.leader), targets, strict=True):
            arm.set_torque(pd_gravity_torque(arm, target, zero))
        cell.step()


def check_scene(task_name: str) -> dict[str, Any]:
    """Compile ``task_name``'s scene, reset it and step :data:`STEP_SECONDS` holding the arms;
    raises :class:`SceneError` on warnings or NaN."""
    task = make_task(task_name)
    cell = Workcell.for_layout(task.layout)
    for condition in task.conditions:
        task.reset(cell, condition, seed=0)
        hold_step(cell, round(STEP_SECONDS / cell.timestep))
        cell.check()
    model = cell.model
    return {
        "ok": True,
        "nq": model.nq,
        "nv": model.nv,
        "nu": model.nu,
        "ngeom": model.ngeom,
        "timestep": cell.timestep,
        "stepped_s": STEP_SECONDS * len(task.conditions),
    }


def render_ms(cell: Workcell, size: tuple[int, int], frames: int) -> dict[str, Any]:
    """Mean wall ms per frame of each camera at ``size`` (after one warm-up frame)."""
    result: dict[str, Any] = {"size": list(size)}
    with Cameras(cell, size) as cameras:
        for role in CAMERAS:
            cameras.render(role)
            start = time.perf_counter()
            for _ in range(frames):
                cameras.render(role)
            result[role] = round((time.perf_counter() - start) / frames * 1e3, 3)
    return result


def speed(cell: Workcell, size: tuple[int, int] | None) -> float:
    """x realtime of holding both arms for :data:`SPEED_SECONDS`, rendering both cameras at
    ``size`` every :data:`CAMERA_PERIOD_STEPS` steps (None: physics and control only)."""
    steps = round(SPEED_SECONDS / cell.timestep)
    cameras = Cameras(cell, size) if size is not None else None
    start = time.perf_counter()
    for _ in range(steps // CAMERA_PERIOD_STEPS):
        hold_step(cell, CAMERA_PERIOD_STEPS)
        if cameras is not None:
            cameras.render_all()
    wall = time.perf_counter() - start
    if cameras is not None:
        cameras.close()
    return round(SPEED_SECONDS / wall, 2)


def raw_step_us(cell: Workcell, steps: int = 2000) -> float:
    """Wall microseconds per bare ``mj_step`` (no Python control)."""
    start = time.perf_counter()
    mujoco.mj_step(cell.model, cell.data, nstep=steps)
    return round((time.perf_counter() - start) / steps * 1e6, 2)


def run_check(options: CheckOptions | None = None) -> dict[str, Any]:
    """The full report (see ``bivla sim check --json``); ``ok`` is False if a scene failed."""
    opts = options or CheckOptions()
    report: dict[str, Any] = {"mujoco": mujoco.__version__, "gl": gl.configure(), "scenes": {}}
    for name in TASKS:
        try:
            report["scenes"][name] = check_scene(name)
        except SceneError as exc:
            report["scenes"][name] = {"ok": False, "error": str(exc)}
    cell = make_task("three-ball").build_workcell()
    make_task("three-ball").reset(cell, "up", seed=0)
    report["render_ms"] = {
        "policy": render_ms(cell, opts.policy_size, opts.frames),
        "native": render_ms(cell, opts.native_size, opts.frames),
    }
    report["speed"] = {
        "mj_step_us": raw_step_us(cell),
        "physics_x_realtime": speed(cell, None),
        "cameras_policy_100hz_x_realtime": speed(cell, opts.policy_size),
        "cameras_native_100hz_x_realtime": speed(cell, opts.native_size),
    }
    report["ok"] = all(scene["ok"] for scene in report["scenes"].values())
    return report
