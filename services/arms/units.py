"""Datasheet figures and unit conversions of the Dynamixel motors of an OpenManipulator-X pair.

Sources (ROBOTIS e-manual, the control table and specification of each model):

* XM430-W350: https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/ -- model number 1020;
  stall torque 4.1 N*m at 2.3 A (12 V); Present/Goal Current 2.69 mA per unit; Current Limit
  default 1193 (3.21 A).
* XC330-T288: https://emanual.robotis.com/docs/en/dxl/x/xc330-t288/ -- model number 1220;
  stall torque 0.92 N*m at 0.8 A (12 V); current 1 mA per unit. Its shipped Current Limit is
  not copied here (910 below is only the emulator's value): the backend reads the motor's.
* Both (the X-series control table): position 4096 counts per revolution (0.088 deg), signed
  32 bit in current control; velocity 0.229 rev/min per unit, signed 32 bit; current signed
  16 bit.

The torque constant is taken as stall torque / stall current, as the simulator does
(:mod:`services.simulator.motor`); the real curve is not linear near stall, so the disturbance
observer absorbs the difference. ``bivla arms check`` reads each motor's model number and
Current Limit, so a unit that differs from these tables is reported, not assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

COUNTS_PER_REV: Final = 4096
RAD_PER_COUNT: Final = 2.0 * math.pi / COUNTS_PER_REV
RAD_S_PER_VELOCITY_UNIT: Final = 0.229 * 2.0 * math.pi / 60.0
"""0.229 rev/min per Present Velocity unit, in rad/s."""


@dataclass(frozen=True)
class MotorUnits:
    """One model: its model number, current unit (A per raw unit) and torque constant.

    Attributes:
        name: the model's name. model_number: what a ping returns.
        amp_per_unit: A per Goal/Present Current unit.
        stall_torque: N*m at ``stall_current`` A (12 V), the datasheet's figures.
        default_current_limit: Current Limit (38) as shipped, raw units.
    """

    name: str
    model_number: int
    amp_per_unit: float
    stall_torque: float
    stall_current: float
    default_current_limit: int

    @property
    def torque_constant(self) -> float:
        """N*m/A, stall torque / stall current."""
        return self.stall_torque / self.stall_current

    def to_raw_current(self, amps: float) -> int:
        """A -> the nearest raw current unit (signed)."""
        return round(amps / self.amp_per_unit)

    def to_amps(self, raw: int) -> float:
        """Raw current unit (signed) -> A."""
        return raw * self.amp_per_unit


XM430_W350: Final = MotorUnits("XM430-W350", 1020, 2.69e-3, 4.1, 2.3, 1193)
XC330_T288: Final = MotorUnits("XC330-T288", 1220, 1.0e-3, 0.92, 0.8, 910)
MODELS: Final = {m.model_number: m for m in (XM430_W350, XC330_T288)}
"""The models this backend drives, by model number."""
MODEL_NAMES: Final = {m.name.lower(): m for m in MODELS.values()}


def counts_to_rad(counts: int) -> float:
    """Present Position (signed counts) -> rad at the motor shaft."""
    return counts * RAD_PER_COUNT


def rad_to_counts(rad: float) -> int:
    """rad at the motor shaft -> the nearest position count."""
    return round(rad / RAD_PER_COUNT)


def velocity_to_rad_s(raw: int) -> float:
    """Present Velocity (signed units) -> rad/s."""
    return raw * RAD_S_PER_VELOCITY_UNIT


def signed(value: int, size: int) -> int:
    """An unsigned little-endian register value of ``size`` bytes as a signed integer."""
    bits = 8 * size
    return value - (1 << bits) if value >= 1 << (bits - 1) else value
