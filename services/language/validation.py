"""Input rules for texts to embed (pure): each 1..max_chars characters, printable, valid UTF-8;
at most max_texts per request."""

from __future__ import annotations

import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass

from services.language.errors import InvalidTextError


@dataclass(frozen=True)
class TextLimits:
    """Attributes: max_texts: texts per request. max_chars: characters per text."""

    max_texts: int = 64
    max_chars: int = 512


def check_text(text: object, limits: TextLimits, where: str = "text") -> str:
    """Return ``text`` if it may be embedded.

    Raises:
        InvalidTextError: not a str, blank, longer than ``limits.max_chars`` characters,
            holding a control character, or not encodable as UTF-8 (lone surrogates, e.g. from
            undecodable command-line bytes).
    """
    if not isinstance(text, str):
        raise InvalidTextError(f"{where}: expected a string, got {type(text).__name__}")
    if not text.strip():
        raise InvalidTextError(f"{where}: empty text (nothing but whitespace or nothing at all)")
    if len(text) > limits.max_chars:
        raise InvalidTextError(f"{where}: {len(text)} characters, the limit is {limits.max_chars}")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InvalidTextError(
            f"{where}: not valid UTF-8 (undecodable character at position {exc.start})"
        ) from None
    for position, char in enumerate(text):
        if unicodedata.category(char) == "Cc":
            raise InvalidTextError(
                f"{where}: control character U+{ord(char):04X} at position {position}"
            )
    return text


def check_texts(texts: Sequence[object], limits: TextLimits) -> list[str]:
    """Return ``texts`` as a list if every one may be embedded and there are 1..max_texts.

    Raises:
        InvalidTextError: no texts, too many, or one text breaks :func:`check_text` (the
            message names its index).
    """
    if len(texts) == 0:
        raise InvalidTextError("no texts to embed")
    if len(texts) > limits.max_texts:
        raise InvalidTextError(
            f"{len(texts)} texts in one request, the limit is {limits.max_texts}"
        )
    return [check_text(text, limits, f"text {i}") for i, text in enumerate(texts)]
