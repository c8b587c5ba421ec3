"""Fixtures of the language tests: tiny models in a temporary HF cache, the real MiniLM."""

from __future__ import annotations

import pytest
from lang_fixtures import CountingEncoder, TinyModel, build_tiny_distilbert, build_tiny_siglip


@pytest.fixture(scope="session")
def tiny_siglip(tmp_path_factory: pytest.TempPathFactory) -> TinyModel:
    return build_tiny_siglip(tmp_path_factory.mktemp("tiny-siglip"))


@pytest.fixture(scope="session")
def tiny_distilbert(tmp_path_factory: pytest.TempPathFactory) -> TinyModel:
    return build_tiny_distilbert(tmp_path_factory.mktemp("tiny-distilbert"))


@pytest.fixture(scope="session")
def minilm():
    """The real bundled MiniLM encoder, loaded once for the whole session."""
    from services.language.encoders import create_encoder

    return create_encoder("minilm")


@pytest.fixture()
def counting_encoder() -> CountingEncoder:
    return CountingEncoder()
