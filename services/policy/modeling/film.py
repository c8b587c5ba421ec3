"""Feature-wise linear modulation (FiLM) from a text embedding.

``y = x * (1 + gamma) + beta`` with ``gamma, beta`` linear in the text features. The generator
starts at zero, so at initialisation every FiLM layer is exactly the identity and the pretrained
backbone's features are unchanged.
"""

from __future__ import annotations

import torch
from torch import nn


class FiLMGenerator(nn.Module):
    """One linear map from text features to ``(gamma, beta)`` of every FiLM site at once.

    Args:
        text_dim: size of the text features, T.
        channels: channel count of each FiLM site, in order.
    """

    def __init__(self, text_dim: int, channels: list[int]) -> None:
        super().__init__()
        self.channels = list(channels)
        self.proj = nn.Linear(text_dim, 2 * sum(self.channels))
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, text: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``text`` (B, T) -> per site ``(gamma, beta)``, each (B, C_i, 1, 1)."""
        out = self.proj(text)
        gammas, betas = out.split([sum(self.channels)] * 2, dim=-1)
        pairs = zip(gammas.split(self.channels, -1), betas.split(self.channels, -1), strict=True)
        return [(g[..., None, None], b[..., None, None]) for g, b in pairs]


def film(x: torch.Tensor, gamma: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Modulate ``x`` (B, C, H, W) by ``gamma, beta`` (B, C, 1, 1): ``x * (1 + gamma) + beta``."""
    return x * (1.0 + gamma) + beta
