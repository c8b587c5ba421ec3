"""The evaluation's error type."""

from __future__ import annotations

from bivla.errors import BivlaError


class EvaluationError(BivlaError):
    """An evaluation could not run (bad job, robot refused a command, worker failed)."""
