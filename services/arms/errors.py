"""Exceptions of the Dynamixel arms. The faults derive from :class:`~bivla.errors.PlantFault`:
the control loop latches ``fault`` with their message and the robot reports it."""

from __future__ import annotations

from bivla.errors import BivlaError, ConfigError, PlantFault


class ArmsError(BivlaError):
    """Base class of the arms' deliberate errors outside the control loop."""


class PortUnavailable(ArmsError):
    """A serial port cannot be opened (absent, busy, no permission); the message says which."""


class CalibrationError(ConfigError):
    """A calibration file is missing, unreadable or invalid; the message names the field."""


class BusFault(PlantFault):
    """A bus stopped answering properly: the port failed (unplugged), no status packet came in
    time (power, cable, ID, baud), or a status packet was corrupt (CRC)."""


class MotorFault(PlantFault):
    """A motor reported a hardware error (overload, overheating, voltage, encoder, shock)."""


class LimitFault(PlantFault):
    """A measured angle left its allowed range, or a command was not finite."""
