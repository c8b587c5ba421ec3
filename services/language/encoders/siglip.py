"""SigLIP's text tower (``SiglipTextModel`` + ``SiglipTokenizer``), as in the paper.

Texts are padded to 64 tokens (``padding="max_length"``) and only ``input_ids`` are given to the
model, as SigLIP was trained: its pooled output is the head applied to the last position.
Longer texts are truncated to 64 tokens.
"""

from __future__ import annotations

from pathlib import Path

from services.language.encoders.base import ENCODERS, EncoderOptions
from services.language.encoders.hub import WEIGHT_FILES, WeightsQuery, resolve_weights
from services.language.encoders.transformer import (
    TransformerEncoder,
    load_network,
    load_tokenizer,
    pooler_output,
    prepare_torch,
)

NAME = "siglip"
MAX_TOKENS = 64
REQUIRED = (("config.json",), WEIGHT_FILES, ("spiece.model",))


def find_weights(options: EncoderOptions) -> Path:
    """The folder of SigLIP's weights (cheap: no torch). Raises MissingWeightsError."""
    model = options.model or ENCODERS[NAME].default_model
    return resolve_weights(WeightsQuery(NAME, model, REQUIRED, (), options.allow_download))


def load(options: EncoderOptions) -> TransformerEncoder:
    """Load SigLIP from ``options.model`` (hub id in the HF cache, or folder).

    Raises:
        MissingWeightsError: the weights are not found. EncoderLoadError: they do not load.
    """
    model = options.model or ENCODERS[NAME].default_model
    folder = find_weights(options)
    from transformers import SiglipTextModel, SiglipTokenizer  # slow: after the cheap checks

    device = prepare_torch(options)
    tokenizer = load_tokenizer(SiglipTokenizer, folder, NAME)
    network = load_network(SiglipTextModel, folder, NAME, device)
    return TransformerEncoder(
        name=NAME,
        model=model,
        dim=int(network.config.projection_size or network.config.hidden_size),
        tokenizer=tokenizer,
        network=network,
        tokenize={"padding": "max_length", "max_length": MAX_TOKENS, "truncation": True},
        inputs=("input_ids",),
        pool=pooler_output,
        device=device,
    )
