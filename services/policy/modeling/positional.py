"""Fixed sinusoidal position embeddings (1-D for sequences, 2-D for feature maps)."""

from __future__ import annotations

import math

import torch


def sine_1d(length: int, dim: int) -> torch.Tensor:
    """Transformer sine/cosine positions, (length, dim) float32."""
    position = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(length, dim)
    table[:, 0::2] = torch.sin(position * freq)
    table[:, 1::2] = torch.cos(position * freq)[:, : dim // 2]
    return table


def sine_2d(height: int, width: int, dim: int) -> torch.Tensor:
    """DETR-style 2-D positions for an (H, W) grid: half of ``dim`` encodes y, half x.

    Returns:
        (H * W, dim) float32, row-major (y outer, x inner) like ``flatten(2)`` of a feature map.
    """
    half = dim // 2
    y = sine_1d(height, half)[:, None, :].expand(height, width, half)
    x = sine_1d(width, half)[None, :, :].expand(height, width, half)
    return torch.cat([y, x], dim=-1).reshape(height * width, dim)
