"""Exceptions of the controller service."""

from __future__ import annotations

from bivla.errors import BivlaError


class ControllerError(BivlaError):
    """Base class of the controller's deliberate errors."""


class ModeTransitionError(ControllerError):
    """A mode change that the state machine does not allow (e.g. ``fault`` -> ``teleop``)."""


class LoopError(ControllerError):
    """The control loop cannot run (bad clock mode, plant mismatch, ...)."""


class ChunkRefused(ControllerError):
    """An action chunk from the policy that the executor cannot use (its ``dt``, shape, size
    or values); the message says which. The robot holds the follower and asks again."""
