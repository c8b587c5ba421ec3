"""Builders for the evaluation tests."""

from __future__ import annotations

from pathlib import Path

from services.policy.configuration import PolicyConfig

TINY = dict(
    image_size=(32, 18), chunk_size=5, dim_model=32, n_heads=2, dim_feedforward=64,
    n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=8, dropout=0.0,
    pretrained=False,
)  # fmt: skip


def tiny_checkpoint(out: Path, steps: int = 3) -> Path:
    """A tiny Bi-ACT checkpoint trained for ``steps`` steps on synthetic DABI samples."""
    from services.policy.data.synthetic import SyntheticDabi
    from services.policy.processing import compute_stats
    from services.policy.training.config import TrainConfig
    from services.policy.training.loop import train

    config = PolicyConfig(variant="bi-act", **TINY)
    dataset = SyntheticDabi(size=2, chunk_size=config.chunk_size, image_size=(32, 18))
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    settings = TrainConfig(steps=steps, batch_size=2, log_every=1, save_every=steps)
    train(config, settings, dataset, stats, None, out, progress=False)
    return out
