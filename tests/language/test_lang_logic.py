"""Pure logic of the language service: LRU cache, input rules, handlers (no zenoh, no model)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from bivla.codec import decode, encode
from bivla.errors import ConfigError, DecodeError
from bivla.messages import EmbedRequest
from bivla.settings import load_settings
from services.language.cache import EmbeddingCache
from services.language.errors import InvalidTextError
from services.language.service import LanguageService
from services.language.settings import LanguageSettings
from services.language.validation import TextLimits, check_text, check_texts

LIMITS = TextLimits(max_texts=3, max_chars=10)


def vector(value: float) -> np.ndarray:
    return np.full(4, value, np.float32)


def test_cache_evicts_the_least_recently_used() -> None:
    cache = EmbeddingCache(2)
    cache.put("a", vector(1))
    cache.put("b", vector(2))
    assert cache.get("a") is not None  # "a" is now the most recent
    cache.put("c", vector(3))
    assert "b" not in cache and "a" in cache and "c" in cache
    assert cache.get("b") is None
    assert (cache.stats.hits, cache.stats.misses, cache.stats.evictions) == (1, 1, 1)


def test_cached_vectors_cannot_be_changed_by_callers() -> None:
    cache = EmbeddingCache(4)
    original = vector(1)
    cache.put("a", original)
    original[:] = 9  # the caller's array is not the cached one
    got = cache.get("a")
    assert got is not None and got.tolist() == [1, 1, 1, 1]
    with pytest.raises(ValueError):
        got[0] = 5


def test_a_zero_capacity_cache_keeps_nothing() -> None:
    cache = EmbeddingCache(0)
    cache.put("a", vector(1))
    assert len(cache) == 0 and cache.get("a") is None
    with pytest.raises(ValueError):
        EmbeddingCache(-1)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty text"),
        ("   ", "empty text"),
        ("x" * 11, "11 characters, the limit is 10"),
        ("a\x00b", "control character U+0000 at position 1"),
        ("line\nbreak", "control character U+000A"),
        ("bad\udcffx", "not valid UTF-8"),  # how undecodable argv bytes arrive in Python
        (b"bytes", "expected a string"),
    ],
)
def test_bad_texts_are_refused_with_the_reason(text, reason) -> None:
    with pytest.raises(InvalidTextError, match=re.escape(reason)):
        check_text(text, LIMITS)


def test_good_texts_pass_unchanged() -> None:
    assert check_texts(["put ball", "ÄÖü 中文", "emoji 🙂"], LIMITS) == [
        "put ball",
        "ÄÖü 中文",
        "emoji 🙂",
    ]
    assert check_text("x" * 10, LIMITS) == "x" * 10


def test_request_level_rules_name_the_bad_text() -> None:
    with pytest.raises(InvalidTextError, match="no texts"):
        check_texts([], LIMITS)
    with pytest.raises(InvalidTextError, match="4 texts in one request, the limit is 3"):
        check_texts(["a"] * 4, LIMITS)
    with pytest.raises(InvalidTextError, match="text 2: empty"):
        check_texts(["a", "b", ""], LIMITS)


def test_invalid_utf8_in_a_message_is_a_decode_error_that_says_so() -> None:
    payload = encode(EmbedRequest(texts=["abc"])).replace(b"abc", b"a\xffc")
    with pytest.raises(DecodeError, match=r"(?i)utf-8"):
        decode(payload, EmbedRequest)


def service(encoder, cache_size: int = 8) -> LanguageService:
    return LanguageService(encoder, EmbeddingCache(cache_size), LIMITS)


def test_embed_uses_the_cache_and_encodes_duplicates_once(counting_encoder) -> None:
    logic = service(counting_encoder)
    first = logic.embed(EmbedRequest(texts=["ab", "cde", "ab"]))
    assert counting_encoder.calls == [["ab", "cde"]]
    assert first.vectors.shape == (3, 4) and first.encoder == "counting" and first.dim == 4
    np.testing.assert_array_equal(first.vectors[0], first.vectors[2])
    second = logic.embed(EmbedRequest(texts=["cde", "f"]))
    assert counting_encoder.calls[-1] == ["f"]
    np.testing.assert_array_equal(second.vectors[0], first.vectors[1])
    assert logic.stats.requests == 2 and logic.stats.encoded == 3
    cached = logic.embed(EmbedRequest(texts=["f"]))
    assert cached.compute_ms == 0.0 and len(counting_encoder.calls) == 2


def test_a_bad_request_encodes_nothing(counting_encoder) -> None:
    logic = service(counting_encoder)
    with pytest.raises(InvalidTextError, match="text 1: control character"):
        logic.embed(EmbedRequest(texts=["ok", "bad\x07"]))
    assert counting_encoder.calls == [] and logic.stats.requests == 0


def test_warm_up_runs_the_encoder_without_caching(counting_encoder) -> None:
    logic = service(counting_encoder)
    assert logic.warm_up() >= 0.0
    assert len(counting_encoder.calls) == 1 and len(logic.cache) == 0


def test_settings_come_from_the_environment_and_bad_values_are_named(monkeypatch) -> None:
    monkeypatch.setenv("BIVLA_LANGUAGE_ENCODER", "siglip")
    monkeypatch.setenv("BIVLA_LANGUAGE_MAX_TEXTS", "8")
    settings = load_settings(LanguageSettings, cache_size=10)
    assert (settings.encoder, settings.max_texts, settings.cache_size) == ("siglip", 8, 10)
    assert settings.allow_download is False and settings.torch_threads == 1
    monkeypatch.setenv("BIVLA_LANGUAGE_MAX_CHARS", "0")
    with pytest.raises(ConfigError, match="BIVLA_LANGUAGE_MAX_CHARS='0'"):
        load_settings(LanguageSettings)
