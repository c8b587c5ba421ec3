"""Errors of the export and view tools (all :class:`~bivla.errors.BivlaError`)."""

from __future__ import annotations

from bivla.errors import BivlaError


class InteropError(BivlaError):
    """A file cannot be exported or viewed, or an optional tool it needs is not installed."""
