"""Training-time augmentation of a :class:`PolicyBatch`: noise on the state, dropping the
state, shifts of the images (DrQ-style), balls painted into the images. All draw from torch's
global RNG, so a seeded run is reproducible. :func:`augment` applies a run's settings in the
order training uses."""

from __future__ import annotations

from dataclasses import replace
from typing import Final, Protocol

import torch

from services.policy.modeling.act import PolicyBatch

MAX_STATE_NOISE = 2.0
"""Largest ``state_noise`` accepted: beyond two stds the state carries next to nothing."""
MAX_STATE_DROPOUT = 0.9
"""Largest ``state_dropout`` accepted: the policy still has to learn to use the state."""
MAX_IMAGE_SHIFT = 16
"""Largest ``image_shift`` accepted, px (the images are 160 x 90 by default)."""
PAINT_RGB: Final = (0.9, 0.25, 0.1)
"""Colour of a painted ball, RGB in [0, 1]: the simulated workcell's balls
(services/simulator/assets.py)."""
PAINT_RADIUS: Final = (3.0, 10.0)
"""Radius range of a painted ball, px of a 160 px wide image (scaled with the width): a ball
on the table seen by the overhead camera (~4 px) to one near the gripper camera (~10 px)."""


class Augmenting(Protocol):
    """The augmentation settings of a run (:class:`~.config.TrainConfig` has them)."""

    state_noise: float
    state_dropout: float
    image_shift: int
    paint_balls: float


def augment(batch: PolicyBatch, settings: Augmenting) -> PolicyBatch:
    """``batch`` through every augmentation of ``settings``: state noise, state dropout, balls
    painted, then the images shifted (so a painted ball moves with the picture)."""
    batch = perturb_state(batch, settings.state_noise)
    batch = drop_state(batch, settings.state_dropout)
    batch = paint_balls(batch, settings.paint_balls)
    return shift_images(batch, settings.image_shift)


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


def paint_balls(batch: PolicyBatch, probability: float) -> PolicyBatch:
    """``batch`` with a ball-like disc painted into each image (B, N_cam, 3, H, W; values in
    [0, 1]) with ``probability`` (torch's global RNG): anywhere in the image, radius in
    :data:`PAINT_RADIUS` (scaled to the width), colour :data:`PAINT_RGB` at a random
    brightness, shaded as if lit from the top left, edge anti-aliased. Each image draws its own;
    state, text and targets untouched. ``probability == 0``: ``batch``.

    Meant against balls the demonstrations never showed (Three-ball's distractors): the
    policy learns that a ball is not the one to act on for being there, and the images of a
    two-source scene no longer say alone which source holds the ball.
    """
    if probability == 0.0:
        return batch
    images = batch.images
    b, n, c, h, w = images.shape
    flat = images.reshape(b * n, c, h, w)
    count, device = b * n, images.device
    chosen = (torch.rand(count, device=device) < probability).float()
    low, high = (r * w / 160.0 for r in PAINT_RADIUS)
    radius = (low + (high - low) * torch.rand(count, device=device)).view(-1, 1, 1)
    cx = (torch.rand(count, device=device) * w).view(-1, 1, 1)
    cy = (torch.rand(count, device=device) * h).view(-1, 1, 1)
    ys = torch.arange(h, device=device, dtype=flat.dtype).view(1, -1, 1) + 0.5
    xs = torch.arange(w, device=device, dtype=flat.dtype).view(1, 1, -1) + 0.5
    distance = torch.sqrt((xs - cx) ** 2 + (ys - cy) ** 2)
    alpha = (radius + 0.5 - distance).clamp(0.0, 1.0) * chosen.view(-1, 1, 1)
    # brightest a third of the radius up and left of the centre, darker towards the far rim
    light = torch.sqrt((xs - cx + radius / 3) ** 2 + (ys - cy + radius / 3) ** 2) / radius
    shade = (1.15 - 0.45 * light).clamp(0.4, 1.15)
    brightness = (0.75 + 0.35 * torch.rand(count, device=device)).view(-1, 1, 1)
    rgb = torch.tensor(PAINT_RGB, device=device, dtype=flat.dtype).view(1, 3, 1, 1)
    colour = (rgb * (shade * brightness).unsqueeze(1)).clamp(0.0, 1.0)
    alpha = alpha.unsqueeze(1)
    painted = flat * (1 - alpha) + colour * alpha
    return replace(batch, images=painted.reshape(b, n, c, h, w))
