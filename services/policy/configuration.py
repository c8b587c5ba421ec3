"""The policy's configuration: one dataclass, saved as the ``model`` section of ``config.json``.

Defaults are sized for CPU training on 2 cores (see ``bivla bench policy``): 160x90 images
(16:9, resized from the robot's 224x126 frames), width 256, chunk k = 50 rows at 100 Hz (0.5 s).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from bivla.joints import STATE_DIM
from services.policy.errors import PolicyConfigError

Variant = Literal["bi-vla", "bi-act"]
VARIANTS: tuple[str, ...] = ("bi-vla", "bi-act")
BACKBONES: tuple[str, ...] = ("efficientnet-lite0", "efficientnet-b0")
CAMERAS: tuple[str, ...] = ("overhead", "gripper")
MAX_FROZEN_BLOCKS = 15
"""Both backbones have 16 MBConv blocks; the last keeps FiLM, so a bi-vla model's images are
always modulated by the instruction."""


@dataclass
class PolicyConfig:
    """Model configuration.

    Attributes:
        variant: ``bi-vla`` (language token + FiLM) or ``bi-act`` (same model, no language).
        encoder: text encoder name (``minilm``, ``siglip``, ...); ``None`` for bi-act.
        text_dim: D of the encoder's embeddings; 0 for bi-act.
        image_size: (W, H) px the cameras are resized to.
        cameras: camera names, in token order; one image encoder is shared by all.
        chunk_size: k, rows per predicted chunk. dt: time between rows, s.
        backbone: ``efficientnet-lite0`` (packaged pretrained weights) or ``efficientnet-b0``
            (pretrained only from ``backbone_weights``, a user-supplied ``.pth`` state dict).
        pretrained: load pretrained backbone weights when the model is first built.
        freeze_backbone: train only FiLM, projections and transformer, not the convolutions.
        frozen_blocks: the stem and the first this many MBConv blocks (of 16) keep their
            pretrained weights and carry no FiLM, so training computes their output once per
            camera frame (:mod:`services.policy.training.feature_cache`) and never back-propagates
            through them; FiLM starts at the next block. 0: FiLM after every block and every
            convolution trained (the paper's encoder). At most :data:`MAX_FROZEN_BLOCKS`.
        dim_model, n_heads, dim_feedforward, dropout: transformer sizes.
        n_encoder_layers: transformer encoder depth (paper: 4).
        n_decoder_layers: decoder depth (paper: 7); all of them are used (see modeling.act).
        n_vae_encoder_layers: depth of the CVAE encoder (training only).
        latent_dim: size of z. use_vae: train with the CVAE (else z = 0 always).
        kl_weight: weight of the KL term in the loss (ACT: 10).
        state_dim, action_dim: 15 (angle, velocity, torque x 5 joints).
    """

    variant: Variant = "bi-vla"
    encoder: str | None = "minilm"
    text_dim: int = 384
    image_size: tuple[int, int] = (160, 90)
    cameras: tuple[str, ...] = CAMERAS
    chunk_size: int = 50
    dt: float = 0.01
    backbone: str = "efficientnet-lite0"
    backbone_weights: str | None = None
    pretrained: bool = True
    freeze_backbone: bool = False
    frozen_blocks: int = 0
    dim_model: int = 256
    n_heads: int = 8
    dim_feedforward: int = 512
    dropout: float = 0.1
    n_encoder_layers: int = 4
    n_decoder_layers: int = 7
    n_vae_encoder_layers: int = 2
    latent_dim: int = 32
    use_vae: bool = True
    kl_weight: float = 10.0
    state_dim: int = STATE_DIM
    action_dim: int = STATE_DIM
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.image_size = tuple(int(v) for v in self.image_size)  # type: ignore[assignment]
        self.cameras = tuple(self.cameras)
        if self.variant == "bi-act":
            self.encoder, self.text_dim = None, 0
        self.validate()

    @property
    def use_language(self) -> bool:
        """True for bi-vla: a language token and FiLM in the image encoder."""
        return self.variant == "bi-vla"

    def validate(self) -> None:
        """Raise :class:`PolicyConfigError` naming the first invalid field."""
        checks = [
            (self.variant in VARIANTS, "variant", f"one of {VARIANTS}"),
            (self.backbone in BACKBONES, "backbone", f"one of {BACKBONES}"),
            (
                len(self.image_size) == 2 and min(self.image_size) >= 16,
                "image_size",
                "(W, H) >= 16",
            ),
            (len(self.cameras) >= 1, "cameras", "at least one camera"),
            (
                0 <= self.frozen_blocks <= MAX_FROZEN_BLOCKS,
                "frozen_blocks",
                f"in 0..{MAX_FROZEN_BLOCKS}",
            ),
            (self.chunk_size >= 1, "chunk_size", ">= 1"),
            (self.dt > 0, "dt", "> 0"),
            (self.dim_model % self.n_heads == 0, "dim_model", "a multiple of n_heads"),
            (self.dim_model % 4 == 0, "dim_model", "a multiple of 4 (2-D sine positions)"),
            (min(self.n_encoder_layers, self.n_decoder_layers) >= 1, "n_*_layers", ">= 1"),
            (self.latent_dim >= 1 and self.kl_weight >= 0, "latent_dim/kl_weight", "valid"),
        ]
        if self.use_language:
            checks.append((self.text_dim > 0 and bool(self.encoder), "text_dim/encoder", "set"))
        for ok, name, rule in checks:
            if not ok:
                raise PolicyConfigError(f"policy config: {name} must be {rule}, got {self!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (tuples become lists)."""
        data = dataclasses.asdict(self)
        data["image_size"] = list(self.image_size)
        data["cameras"] = list(self.cameras)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error (a newer checkpoint)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise PolicyConfigError(f"policy config: unknown fields {unknown}")
        return cls(**data)
