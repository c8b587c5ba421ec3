"""Gymnasium's entry point of the bivla environments (registered by :mod:`bivla.gym`).

It chooses MuJoCo's OpenGL backend (:func:`services.simulator.gl.configure`) and only then
imports the environment, whose modules import ``mujoco``, which reads ``MUJOCO_GL`` at import.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from services.simulator import gl


def make(**kwargs: Any) -> gymnasium.Env:
    """A :class:`~services.controller.robot.gym_env.BivlaEnv` of ``kwargs`` (task, condition,
    time_limit, render_mode)."""
    gl.configure()
    from services.controller.robot.gym_env import BivlaEnv

    return BivlaEnv(**kwargs)
