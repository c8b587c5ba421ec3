"""Tiny policy configs, fake embeddings and observations for the policy tests (no encoder)."""

from __future__ import annotations

import cv2
import numpy as np

from bivla.messages import Frame, Observation
from bivla.messages.robot import FrameEncoding
from services.policy.configuration import PolicyConfig

TEXT_DIM = 16


def tiny_config(**changes) -> PolicyConfig:
    """Small image, width 32, one layer each: seconds to train on one core."""
    values = dict(
        image_size=(32, 18), chunk_size=5, dim_model=32, n_heads=2, dim_feedforward=64,
        n_encoder_layers=1, n_decoder_layers=2, n_vae_encoder_layers=1, latent_dim=8,
        encoder="fake", text_dim=TEXT_DIM, dropout=0.0, pretrained=False,
    )  # fmt: skip
    values.update(changes)
    return PolicyConfig(**values)


def fake_embeddings(tasks, dim: int = TEXT_DIM, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    vectors = rng.normal(size=(len(tasks), dim)).astype(np.float32)
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    return dict(zip(tasks, vectors, strict=True))


def frame(camera: str, width: int = 224, height: int = 126, jpeg: bool = True) -> Frame:
    rng = np.random.default_rng(len(camera))
    rgb = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    if jpeg:
        data = cv2.imencode(".jpg", rgb)[1].tobytes()
        return Frame(time=0.0, seq=1, camera=camera, encoding=FrameEncoding.JPEG, width=width,
                     height=height, data=data)  # fmt: skip
    return Frame(time=0.0, seq=1, camera=camera, encoding=FrameEncoding.RAW, width=width,
                 height=height, data=rgb.tobytes())  # fmt: skip


def observation(embedding=None, encoder=None, jpeg: bool = True) -> Observation:
    follower = np.linspace(-1, 1, 15).reshape(3, 5)
    return Observation(
        robot="omx0", episode="e1", seq=7, time=1.25, follower=follower,
        overhead=frame("overhead", jpeg=jpeg), gripper=frame("gripper", 320, 180, jpeg=jpeg),
        instruction="put ball upward", embedding=embedding, encoder=encoder,
    )  # fmt: skip


def trained_tiny_checkpoint(out, variant: str = "bi-vla", steps: int = 3):
    """A tiny checkpoint trained for a few steps on synthetic DABI samples (seconds)."""
    from services.policy.data.synthetic import SyntheticDabi
    from services.policy.processing import compute_stats
    from services.policy.training.config import TrainConfig
    from services.policy.training.loop import train

    config = tiny_config(variant=variant)
    dataset = SyntheticDabi(size=2, chunk_size=config.chunk_size, image_size=(32, 18))
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    embeddings = fake_embeddings(dataset.tasks) if config.use_language else None
    settings = TrainConfig(steps=steps, batch_size=2, log_every=1, save_every=steps)
    train(config, settings, dataset, stats, embeddings, out, progress=False)
    return out
