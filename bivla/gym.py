"""Registers the tasks as Gymnasium environments (imports gymnasium, nothing of the services).

``import bivla.gym`` then ``gymnasium.make("bivla/TwoTarget-v0", condition="up")``, or with no
import at all ``gymnasium.make("bivla.gym:bivla/TwoTarget-v0")`` (gymnasium imports the module
named before the colon). The environments: :class:`services.controller.robot.gym_env.BivlaEnv`,
made by :func:`services.controller.robot.gym_entry.make` (which sets up rendering first).
"""

from __future__ import annotations

from typing import Final

import gymnasium

ENVS: Final = {
    "bivla/TwoTarget-v0": "two-target",
    "bivla/TwoSource-v0": "two-source",
    "bivla/ThreeBall-v0": "three-ball",
}
"""Environment id -> task."""
MAX_EPISODE_STEPS: Final = 2500
"""25 s of 100 Hz steps: past every task's time limit (20 s), so the judge ends an episode."""


def register() -> None:
    """Register every id of :data:`ENVS` (again: a no-op)."""
    for env_id, task in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="services.controller.robot.gym_entry:make",
                kwargs={"task": task},
                max_episode_steps=MAX_EPISODE_STEPS,
            )


register()
