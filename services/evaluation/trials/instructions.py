"""The instruction's embedding in an evaluation worker: the checkpoint's text encoder, loaded
once per process, and each text embedded once."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

_ENCODERS: dict[str, Any] = {}
"""Text encoders loaded in this process, by name (loading one takes seconds)."""
_EMBEDDINGS: dict[tuple[str, str], np.ndarray] = {}
"""(encoder, text) -> embedding, resolved once per process."""
_ENCODERS_LOCK = threading.Lock()


def embed(encoder: str, text: str) -> np.ndarray:
    """The ``(D,)`` float32 embedding of ``text`` by ``encoder``, as the language service gives:
    from the embeddings stored on disk (:mod:`services.language.stored`) when known there, so a
    worker loads the encoder only for a new instruction.

    Raises:
        services.language.errors.MissingWeightsError / UnknownEncoderError: no such encoder
            or no weights for it on this machine.
    """
    from services.language.stored import embed_stored

    with _ENCODERS_LOCK:  # trial slots share them (services.evaluation.trials.batch)
        if (encoder, text) not in _EMBEDDINGS:
            vector = embed_stored(encoder, [text], lambda: _encoder(encoder))[0].copy()
            vector.flags.writeable = False  # shared by every trial of this process
            _EMBEDDINGS[encoder, text] = vector
        return _EMBEDDINGS[encoder, text]


def _encoder(name: str) -> Any:
    if name not in _ENCODERS:
        from services.language.encoders import create_encoder

        _ENCODERS[name] = create_encoder(name)
    return _ENCODERS[name]
