"""The ACT-style transformer CVAE of Bi-VLA / Bi-ACT.

Tokens of the main encoder: ``[z, state, language, image tokens of every camera]`` (Bi-ACT has no
language token and no FiLM; the code is the same). The decoder runs ``k`` learned queries through
**all** ``n_decoder_layers`` layers. The original ACT code (``detr_vae.py``) built 7 decoder
layers but returned only the first layer's output (``hs[0]`` with ``return_intermediate``), so
its "7 layers" acted as one; this model uses every layer it declares.

All action/state tensors here are normalised (see :mod:`services.policy.processing`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from services.policy.configuration import PolicyConfig
from services.policy.errors import PolicyError
from services.policy.modeling.backbone import FilmEfficientNet
from services.policy.modeling.film import FiLMGenerator
from services.policy.modeling.positional import sine_1d, sine_2d


@dataclass
class PolicyBatch:
    """Model inputs (normalised).

    Attributes:
        state: (B, 15) follower state. images: (B, N_cam, 3, H, W) in [0, 1].
        text: (B, D) instruction embedding, or ``None`` (bi-act).
        actions: (B, k, 15) target leader chunk (training), or ``None`` (inference: z = 0).
        action_is_pad: (B, k) bool, rows past the episode end.
        features: (B, N_cam, C, h, w) the backbone's lower-trunk output for ``images``
            (training's per-frame cache), or ``None``: computed from ``images``.
    """

    state: torch.Tensor
    images: torch.Tensor
    text: torch.Tensor | None = None
    actions: torch.Tensor | None = None
    action_is_pad: torch.Tensor | None = None
    features: torch.Tensor | None = None


def _encoder(config: PolicyConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        config.dim_model, config.n_heads, config.dim_feedforward, config.dropout,
        activation="gelu", batch_first=True, norm_first=True,
    )  # fmt: skip
    norm = nn.LayerNorm(config.dim_model)
    return nn.TransformerEncoder(layer, layers, norm=norm, enable_nested_tensor=False)


def _decoder(config: PolicyConfig) -> nn.TransformerDecoder:
    layer = nn.TransformerDecoderLayer(
        config.dim_model, config.n_heads, config.dim_feedforward, config.dropout,
        activation="gelu", batch_first=True, norm_first=True,
    )  # fmt: skip
    return nn.TransformerDecoder(
        layer, config.n_decoder_layers, norm=nn.LayerNorm(config.dim_model)
    )


class VaeEncoder(nn.Module):
    """CVAE encoder over ``[CLS, state, action chunk]`` -> ``(mu, logvar)``, each (B, latent)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        d = config.dim_model
        self.cls = nn.Parameter(torch.zeros(1, 1, d))
        self.state_proj = nn.Linear(config.state_dim, d)
        self.action_proj = nn.Linear(config.action_dim, d)
        self.encoder = _encoder(config, config.n_vae_encoder_layers)
        self.out = nn.Linear(d, 2 * config.latent_dim)
        nn.init.zeros_(self.out.weight)  # z ~ N(0, I) at init: KL starts at 0
        nn.init.zeros_(self.out.bias)
        self.register_buffer("pos", sine_1d(config.chunk_size + 2, d)[None], persistent=False)

    def forward(
        self, state: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``state`` (B, 15), ``actions`` (B, k, 15), ``is_pad`` (B, k) -> mu, logvar."""
        batch = state.shape[0]
        cls = self.cls.expand(batch, -1, -1)
        tokens = torch.cat([cls, self.state_proj(state)[:, None], self.action_proj(actions)], 1)
        mask = None
        if is_pad is not None:
            mask = torch.cat(
                [torch.zeros(batch, 2, dtype=torch.bool, device=is_pad.device), is_pad], 1
            )
        out = self.encoder(tokens + self.pos, src_key_padding_mask=mask)
        return self.out(out[:, 0]).chunk(2, dim=-1)


class BiVLAModel(nn.Module):
    """FiLM-EfficientNet + text + transformer CVAE -> (B, k, 15) normalised leader chunk.

    Args:
        config: the model configuration.
        backbone_weights: state dict file for the backbone (pretrained), or ``None``.
    """

    def __init__(self, config: PolicyConfig, backbone_weights: str | None = None) -> None:
        super().__init__()
        self.config = config
        d = config.dim_model
        self.backbone = FilmEfficientNet(
            config.backbone, backbone_weights, config.freeze_backbone, config.frozen_blocks
        )
        self.image_proj = nn.Conv2d(self.backbone.out_channels, d, kernel_size=1)
        self.camera_embed = nn.Parameter(torch.randn(len(config.cameras), d) * 0.02)
        self.state_proj = nn.Linear(config.state_dim, d)
        self.latent_proj = nn.Linear(config.latent_dim, d)
        n_tokens = 3 if config.use_language else 2
        self.token_pos = nn.Parameter(torch.randn(n_tokens, d) * 0.02)
        if config.use_language:
            self.lang_proj = nn.Linear(config.text_dim, d)
            self.film = FiLMGenerator(config.text_dim, self.backbone.block_channels)
        self.vae = VaeEncoder(config) if config.use_vae else None
        self.encoder = _encoder(config, config.n_encoder_layers)
        self.decoder = _decoder(config)
        self.queries = nn.Parameter(torch.randn(config.chunk_size, d) * 0.02)
        self.head = nn.Linear(d, config.action_dim)

    def image_tokens(
        self, images: torch.Tensor, text: torch.Tensor | None, lower: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``images`` (B, N_cam, 3, H, W) -> (B, N_cam * h * w, d) tokens with positions.

        ``lower``: the backbone's lower-trunk output for these images (B, N_cam, C, h', w'),
        when already known (then ``images`` is not read)."""
        batch, n_cam = images.shape[:2]
        films = None
        if self.config.use_language and text is not None:
            films = self.film(text.repeat_interleave(n_cam, dim=0))
        trunk = None if lower is None else lower.flatten(0, 1)
        feats = self.image_proj(self.backbone(images.flatten(0, 1), films, trunk))
        _, d, h, w = feats.shape
        feats = feats.flatten(2).transpose(1, 2).reshape(batch, n_cam, h * w, d)
        pos = sine_2d(h, w, d).to(feats)[None, None]
        return (feats + pos + self.camera_embed[None, :, None]).flatten(1, 2)

    def latent(
        self, batch: PolicyBatch
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor] | None]:
        """z (B, latent): sampled from the CVAE encoder in training, zeros otherwise."""
        size = (batch.state.shape[0], self.config.latent_dim)
        if self.vae is None or batch.actions is None or not self.training:
            return batch.state.new_zeros(size), None
        mu, logvar = self.vae(batch.state, batch.actions, batch.action_is_pad)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        return z, (mu, logvar)

    def forward(
        self, batch: PolicyBatch
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor] | None]:
        """-> predicted chunk (B, k, action_dim), and ``(mu, logvar)`` when the CVAE ran."""
        z, dist = self.latent(batch)
        tokens = [self.latent_proj(z), self.state_proj(batch.state)]
        if self.config.use_language:
            if batch.text is None:
                raise PolicyError("bi-vla model needs batch.text (B, D)")
            tokens.append(self.lang_proj(batch.text))
        first = torch.stack(tokens, dim=1) + self.token_pos[None]
        images = self.image_tokens(batch.images, batch.text, batch.features)
        memory = self.encoder(torch.cat([first, images], 1))
        queries = self.queries[None].expand(z.shape[0], -1, -1)
        return self.head(self.decoder(queries, memory)), dist


def act_loss(
    pred: torch.Tensor,
    batch: PolicyBatch,
    dist: tuple[torch.Tensor, torch.Tensor] | None,
    kl_weight: float,
) -> dict[str, torch.Tensor]:
    """L1 over non-padded rows + ``kl_weight`` * KL(q(z) || N(0, I)); returns loss, l1, kl."""
    if batch.actions is None:
        raise PolicyError("act_loss needs batch.actions (B, k, 15)")
    l1 = F.l1_loss(pred, batch.actions, reduction="none")
    if batch.action_is_pad is not None:
        keep = (~batch.action_is_pad)[..., None].to(l1)
        l1 = (l1 * keep).sum() / (keep.sum() * l1.shape[-1]).clamp_min(1.0)
    else:
        l1 = l1.mean()
    kl = pred.new_zeros(())
    if dist is not None:
        mu, logvar = dist
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
    return {"loss": l1 + kl_weight * kl, "l1": l1, "kl": kl}
