"""Exception types of the simulator service (all :class:`bivla.errors.BivlaError`)."""

from __future__ import annotations

from bivla.errors import BivlaError


class SimulatorError(BivlaError):
    """Base class of every deliberate simulator error."""


class UnknownTaskError(SimulatorError):
    """A task name is not in the registry; the message names the known tasks."""


class UnknownConditionError(SimulatorError):
    """A condition is not one of the task's conditions; the message names them."""


class UnknownNameError(SimulatorError):
    """A MuJoCo element (joint, body, camera, ...) of that name is not in the model."""


class UnreachableError(SimulatorError):
    """Inverse kinematics found no joint configuration for a pose (out of reach or limits)."""


class SceneError(SimulatorError):
    """A scene failed to compile, warned while stepping, or produced NaN."""


class RenderError(SimulatorError):
    """The offscreen renderer could not be created (no EGL/OSMesa) or failed to render."""
