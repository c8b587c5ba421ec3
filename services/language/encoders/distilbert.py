"""DistilBERT (``distilbert-base-uncased``), mean pooling: the paper's small-encoder baseline."""

from __future__ import annotations

from pathlib import Path

from services.language.encoders.base import ENCODERS, EncoderOptions
from services.language.encoders.hub import WEIGHT_FILES, WeightsQuery, resolve_weights
from services.language.encoders.transformer import (
    TransformerEncoder,
    load_network,
    load_tokenizer,
    mean_pool,
    prepare_torch,
)

NAME = "distilbert"
MAX_TOKENS = 128
REQUIRED = (("config.json",), WEIGHT_FILES, ("tokenizer.json", "vocab.txt"))
ALIASES = ("distilbert/distilbert-base-uncased",)


def find_weights(options: EncoderOptions) -> Path:
    """The folder of DistilBERT's weights (cheap: no torch). Raises MissingWeightsError."""
    model = options.model or ENCODERS[NAME].default_model
    aliases = ALIASES if options.model is None else ()
    return resolve_weights(WeightsQuery(NAME, model, REQUIRED, aliases, options.allow_download))


def load(options: EncoderOptions) -> TransformerEncoder:
    """Load DistilBERT from ``options.model`` (hub id in the HF cache, or folder).

    Raises:
        MissingWeightsError: the weights are not found. EncoderLoadError: they do not load.
    """
    model = options.model or ENCODERS[NAME].default_model
    folder = find_weights(options)
    from transformers import AutoTokenizer, DistilBertModel  # slow: after the cheap checks

    device = prepare_torch(options)
    tokenizer = load_tokenizer(AutoTokenizer, folder, NAME)
    network = load_network(DistilBertModel, folder, NAME, device)
    return TransformerEncoder(
        name=NAME,
        model=model,
        dim=int(network.config.dim),
        tokenizer=tokenizer,
        network=network,
        tokenize={"padding": True, "max_length": MAX_TOKENS, "truncation": True},
        inputs=("input_ids", "attention_mask"),
        pool=mean_pool,
        device=device,
    )
