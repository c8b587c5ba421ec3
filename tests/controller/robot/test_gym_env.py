"""The tasks as Gymnasium environments: gymnasium's own checker, the registry, and the shipped
policy driving one to an outcome through the robot's chunk executor."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bivla.messages import Frame, FrameEncoding, Observation
from services.controller.robot.executor import ChunkExecutor

SHIPPED = Path(__file__).resolve().parents[3] / "checkpoints" / "bi-vla-default"


@pytest.fixture()
def env():
    made = gymnasium.make("bivla.gym:bivla/TwoTarget-v0", condition="up")  # no import needed
    yield made
    made.close()


def test_gymnasiums_checker_passes(env) -> None:
    check_env(env.unwrapped, skip_render_check=True)


def test_every_task_is_registered_with_lerobots_keys() -> None:
    import bivla.gym

    for env_id in bivla.gym.ENVS:
        made = gymnasium.make(env_id)
        try:
            obs, info = made.reset(seed=1, options={"condition": "down"})
            assert set(obs) == {"observation.state", "observation.images.overhead",
                                "observation.images.gripper", "task"}  # fmt: skip
            assert obs["observation.images.gripper"].shape == (126, 224, 3)
            assert info["condition"] == "down" and info["seed"] == 1 and info["outcome"] is None
        finally:
            made.close()


def test_holding_still_reaches_no_phase_and_the_same_seed_gives_the_same_scene(env) -> None:
    first, _ = env.reset(seed=5)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first["observation.images.overhead"],
                                  again["observation.images.overhead"])  # fmt: skip
    hold = np.concatenate([first["observation.state"][:5], np.zeros(10, np.float32)])
    for _ in range(300):
        obs, reward, terminated, _, info = env.step(hold)
    assert reward == 0.0 and not terminated and info["phases"] == {}
    np.testing.assert_allclose(obs["observation.state"][:5], hold[:5], atol=0.02)


def _frame(camera: str, image: np.ndarray) -> Frame:
    return Frame(time=0.0, seq=0, camera=camera, encoding=FrameEncoding.RAW,
                 width=image.shape[1], height=image.shape[0], data=image.tobytes())  # fmt: skip


def _observation(obs: dict, embedding: np.ndarray, step: int) -> Observation:
    return Observation(
        robot="gym", episode="gym", seq=step, time=step * 0.01,
        follower=obs["observation.state"].reshape(3, 5).astype(np.float64),
        overhead=_frame("overhead", obs["observation.images.overhead"]),
        gripper=_frame("gripper", obs["observation.images.gripper"]),
        instruction=obs["task"], embedding=embedding, encoder="minilm",
    )  # fmt: skip


@pytest.mark.slow
def test_the_shipped_policy_drives_an_env_to_an_outcome() -> None:
    """Chunks through the robot's executor (a new one every 0.1 s, ensembled), one row a step."""
    from services.language.encoders import create_encoder
    from services.policy.inference import Policy

    policy, encoder = Policy.load(SHIPPED), create_encoder("minilm")
    env = gymnasium.make("bivla.gym:bivla/TwoTarget-v0")  # registers itself, in any test order
    try:
        obs, info = env.reset(seed=100, options={"condition": "down"})
        embedding = np.asarray(encoder.encode([obs["task"]])[0], np.float32)
        executor, total, step, done = ChunkExecutor(), 0.0, 0, False
        while not done:
            now = step * 0.01
            if executor.needs_request(now):
                executor.mark_requested(now)
                chunk = policy.predict(_observation(obs, embedding, step))
                executor.add_chunk(chunk.time, chunk.dt, chunk.actions, now=now)
            action = executor.reference(now + 0.01).reshape(-1).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            total, step, done = total + reward, step + 1, terminated or truncated
    finally:
        env.close()
    assert info["outcome"] in ("success", "dropped", "timeout", "fault")
    assert total == (1.0 if info["is_success"] else 0.0)
    assert list(info["phases"]) == ["pick", "move", "place"][: len(info["phases"])]
