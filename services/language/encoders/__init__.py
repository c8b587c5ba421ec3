"""Text encoders behind one interface: ``encode(texts) -> (N, D) float32``, L2-normalised."""

from services.language.encoders.base import (
    ENCODERS,
    Encoder,
    EncoderOptions,
    EncoderSpec,
    create_encoder,
    encoder_spec,
    find_weights,
    l2_normalise,
)

__all__ = [
    "ENCODERS",
    "Encoder",
    "EncoderOptions",
    "EncoderSpec",
    "create_encoder",
    "encoder_spec",
    "find_weights",
    "l2_normalise",
]
