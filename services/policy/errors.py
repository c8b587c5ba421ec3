"""Exception types of the policy service (all :class:`bivla.errors.BivlaError`)."""

from __future__ import annotations

from bivla.errors import BivlaError


class PolicyError(BivlaError):
    """Base class of every deliberate policy error."""


class PolicyConfigError(PolicyError):
    """A policy/training setting is invalid; the message names the field and the value."""


class ObservationError(PolicyError):
    """An observation does not fit the checkpoint (embedding dim, encoder name, frame bytes)."""


class CheckpointError(PolicyError):
    """A checkpoint folder is missing files, or its files are corrupt or inconsistent."""


class BackboneWeightsError(PolicyError):
    """Pretrained backbone weights were requested but are missing or do not fit the model."""
