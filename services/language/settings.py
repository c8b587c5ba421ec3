"""Typed settings of the language service (environment prefix ``BIVLA_LANGUAGE_``)."""

from __future__ import annotations

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.language.encoders.base import ENCODERS


class LanguageSettings(BaseSettings):
    """What the language service loads and which inputs it accepts.

    Read once at the edge with :func:`bivla.settings.load_settings`.

    Attributes:
        encoder: ``minilm`` (bundled, works offline), ``siglip`` or ``distilbert``.
        model: hub id (resolved in the Hugging Face cache) or local folder of the weights;
            ``None``: the encoder's default id (e.g. ``google/siglip-base-patch16-224``).
        allow_download: let a missing hub model be downloaded (needs internet); off by default.
        cache_size: embeddings kept in the LRU cache (0 disables it), entries.
        max_texts: most texts in one request.
        max_chars: longest accepted text, characters.
        torch_threads: intra-op CPU threads of torch. 1 by default: on a busy 2-core machine
            2 threads made one MiniLM forward pass ~50x slower (700 ms vs 14 ms).
        device: torch device (``cpu``, ``cuda``).
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_LANGUAGE_", extra="forbid")

    encoder: str = "minilm"
    model: str | None = None
    allow_download: bool = False
    cache_size: int = Field(default=4096, ge=0)
    max_texts: int = Field(default=64, ge=1, le=4096)
    max_chars: int = Field(default=512, ge=1, le=100_000)
    torch_threads: int = Field(default=1, ge=1, le=256)
    device: str = "cpu"

    @field_validator("encoder")
    @classmethod
    def _known_encoder(cls, value: str) -> str:
        if value not in ENCODERS:
            raise ValueError(f"unknown encoder; known encoders: {', '.join(sorted(ENCODERS))}")
        return value
