"""Exception types of the language service (all :class:`bivla.errors.BivlaError`)."""

from __future__ import annotations

from bivla.errors import BivlaError


class LanguageError(BivlaError):
    """Base class of every deliberate language-service error."""


class UnknownEncoderError(LanguageError):
    """An encoder name is not registered; the message names the known encoders."""


class MissingWeightsError(LanguageError):
    """An encoder's weights were not found; the message names every place looked and how to
    get them. Never answered by silently using another encoder."""


class EncoderLoadError(LanguageError):
    """Weights were found but could not be loaded (corrupt, incomplete, wrong architecture)."""


class InvalidTextError(LanguageError):
    """A text to embed breaks an input rule (empty, too long, control characters, not UTF-8,
    too many texts); the message says which text and which rule."""
