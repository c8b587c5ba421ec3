"""``Policy.predict``: observation validation, frame handling, physical units, model id."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from policy_helpers import TEXT_DIM, fake_embeddings, observation, tiny_config

from bivla.messages import ActionChunk
from services.policy.checkpoint import save_checkpoint
from services.policy.errors import ObservationError
from services.policy.inference import Policy
from services.policy.modeling.act import BiVLAModel
from services.policy.processing import NormStats, decode_frame, prepare_image

STATS = NormStats(
    np.linspace(0, 1, 15), np.full(15, 2.0), np.linspace(-3, 3, 15), np.linspace(0.5, 2, 15)
)


def _policy(tmp_path: Path, **changes) -> Policy:
    torch.manual_seed(0)
    config = tiny_config(**changes)
    save_checkpoint(tmp_path, BiVLAModel(config), config, STATS, step=0)
    return Policy.load(tmp_path)


@pytest.fixture()
def embedding() -> np.ndarray:
    return fake_embeddings(["put ball upward"])["put ball upward"]


def test_predict_returns_a_physical_chunk(tmp_path: Path, embedding: np.ndarray) -> None:
    policy = _policy(tmp_path)
    obs = observation(embedding, "fake")
    chunk = policy.predict(obs)
    assert isinstance(chunk, ActionChunk)
    assert chunk.actions.shape == (5, 15) and chunk.actions.dtype == np.float64
    assert chunk.dt == 0.01 and chunk.seq == 7 and chunk.time == 1.25
    assert chunk.encoder == "fake" and chunk.model_id.startswith(tmp_path.name + "-")
    assert len(chunk.model_id) == len(tmp_path.name) + 11 and chunk.inference_ms > 0
    normalised = policy.predict_normalised(policy.batch(obs))[0].double().numpy()
    expected = normalised * STATS.action_std + STATS.action_mean
    np.testing.assert_allclose(chunk.actions, expected, rtol=1e-6, atol=1e-6)


def test_raw_and_jpeg_frames_of_any_size_are_resized(tmp_path: Path, embedding) -> None:
    policy = _policy(tmp_path)
    batch = policy.batch(observation(embedding, "fake", jpeg=False))
    assert batch.images.shape == (1, 2, 3, 18, 32) and batch.text.shape == (1, TEXT_DIM)
    assert policy.predict(observation(embedding, "fake", jpeg=True)).actions.shape == (5, 15)
    rgb = decode_frame(observation(jpeg=False).gripper)
    assert rgb.shape == (180, 320, 3)
    image = prepare_image(rgb, (32, 18))
    assert image.shape == (3, 18, 32) and image.min() >= 0.0 and image.max() <= 1.0


def test_state_is_normalised_with_the_checkpoint_stats(tmp_path: Path, embedding) -> None:
    policy = _policy(tmp_path)
    obs = observation(embedding, "fake")
    expected = (obs.follower.reshape(-1) - STATS.state_mean) / STATS.state_std
    np.testing.assert_allclose(policy.batch(obs).state[0].numpy(), expected, rtol=1e-6)


@pytest.mark.parametrize(
    ("vector", "encoder", "message"),
    [
        (None, "fake", "has none"),
        (np.ones(TEXT_DIM + 1, np.float32), "fake", "makes 16"),
        (np.ones(TEXT_DIM, np.float32), "minilm", "trained with 'fake'"),
        (np.ones(TEXT_DIM, np.float32), None, "encoder None"),
    ],
)
def test_a_mismatched_embedding_is_rejected(tmp_path: Path, vector, encoder, message) -> None:
    policy = _policy(tmp_path)
    with pytest.raises(ObservationError, match=message):
        policy.predict(observation(vector, encoder))


def test_bi_act_ignores_language(tmp_path: Path, embedding) -> None:
    policy = _policy(tmp_path, variant="bi-act")
    plain = policy.predict(observation())
    assert plain.encoder is None
    with_text = policy.predict(observation(embedding, "minilm"))
    np.testing.assert_array_equal(plain.actions, with_text.actions)


def test_a_corrupt_jpeg_is_an_observation_error(tmp_path: Path, embedding) -> None:
    policy = _policy(tmp_path)
    obs = observation(embedding, "fake")
    broken = obs.replace(overhead=obs.overhead.replace(data=b"not a jpeg"))
    with pytest.raises(ObservationError, match="not a valid JPEG"):
        policy.predict(broken)
