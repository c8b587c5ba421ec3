"""Training-time augmentation of a :class:`PolicyBatch`: noise on the state, dropping the
state, shifts of the images (DrQ-style). All draw from torch's global RNG, so a seeded run is
reproducible."""

from __future__ import annotations

from dataclasses import replace

import torch

from services.policy.modeling.act import PolicyBatch

MAX_STATE_NOISE = 2.0
"""Largest ``state_noise`` accepted: beyond two stds the state carries next to nothing."""
MAX_STATE_DROPOUT = 0.9
"""Largest ``state_dropout`` accepted: the policy still has to learn to use the state."""
MAX_IMAGE_SHIFT = 16
"""Largest ``image_shift`` accepted, px (the images are 160 x 90 by default)."""


def perturb_state(batch: PolicyBatch, sigma: float) -> PolicyBatch:
    """``batch`` with ``N(0, sigma^2)`` noise (torch's global RNG) added to its normalised
    ``state`` (B, 15); images, text and target actions untouched. ``sigma == 0``: ``batch``."""
    if sigma == 0.0:
        return batch
    return replace(batch, state=batch.state + sigma * torch.randn_like(batch.state))


def drop_state(batch: PolicyBatch, probability: float) -> PolicyBatch:
    """``batch`` with the normalised ``state`` (B, 15) of each sample set to 0 (the dataset
    mean) with ``probability`` (torch's global RNG), so for those samples only the images and
    the instruction tell where the arm is; the rest untouched. ``probability == 0``: ``batch``."""
    if probability == 0.0:
        return batch
    keep = torch.rand(batch.state.shape[0], 1, device=batch.state.device) >= probability
    return replace(batch, state=batch.state * keep)


def shift_images(batch: PolicyBatch, pixels: int) -> PolicyBatch:
    """``batch`` with every image (B, N_cam, 3, H, W) translated by a random integer offset in
    ``[-pixels, pixels]`` px along each axis (torch's global RNG), the border filled by
    repeating edge pixels; state, text and targets untouched. ``pixels == 0``: ``batch``."""
    if pixels == 0:
        return batch
    images = batch.images
    b, n, c, h, w = images.shape
    flat = images.reshape(b * n, c, h, w)
    padded = torch.nn.functional.pad(flat, (pixels,) * 4, mode="replicate")
    dx, dy = torch.randint(0, 2 * pixels + 1, (2, b * n)).tolist()
    crops = [
        padded[i, :, y : y + h, x : x + w] for i, (x, y) in enumerate(zip(dx, dy, strict=True))
    ]
    return replace(batch, images=torch.stack(crops).reshape(b, n, c, h, w))
