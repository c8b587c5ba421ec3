"""The X-series control table (Protocol 2.0) entries this backend uses: (address, size in bytes).

Source: the control tables of the XM430-W350 and XC330-T288 pages of the ROBOTIS e-manual
(https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/#control-table); the addresses below are
the same on both models. EEPROM entries (address < 64) can be written only with torque off.
"""

from __future__ import annotations

from typing import Final

MODEL_NUMBER: Final = (0, 2)
FIRMWARE_VERSION: Final = (6, 1)
ID: Final = (7, 1)
BAUD_RATE: Final = (8, 1)
RETURN_DELAY_TIME: Final = (9, 1)
OPERATING_MODE: Final = (11, 1)
TEMPERATURE_LIMIT: Final = (31, 1)
MAX_VOLTAGE_LIMIT: Final = (32, 2)
MIN_VOLTAGE_LIMIT: Final = (34, 2)
CURRENT_LIMIT: Final = (38, 2)
TORQUE_ENABLE: Final = (64, 1)
STATUS_RETURN_LEVEL: Final = (68, 1)
HARDWARE_ERROR_STATUS: Final = (70, 1)
BUS_WATCHDOG: Final = (98, 1)
GOAL_CURRENT: Final = (102, 2)
PRESENT_CURRENT: Final = (126, 2)
PRESENT_VELOCITY: Final = (128, 4)
PRESENT_POSITION: Final = (132, 4)
PRESENT_INPUT_VOLTAGE: Final = (144, 2)
PRESENT_TEMPERATURE: Final = (146, 1)
EEPROM_END: Final = 64

PRESENT_BLOCK: Final = (126, 10)
"""Present Current, Velocity and Position: one contiguous sync read per tick."""

CURRENT_CONTROL_MODE: Final = 0
"""Operating Mode value of current control (3, position control, is the shipped default)."""
BUS_WATCHDOG_UNIT_S: Final = 0.020
"""Bus Watchdog unit: 20 ms. 0 disables it; a tripped watchdog reads 255 (-1)."""
BAUD_CODES: Final = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
                     6: 4_000_000, 7: 4_500_000}  # fmt: skip
"""Baud Rate (8) register value -> bit/s (57600 as shipped)."""

HARDWARE_ERRORS: Final = {
    0: "input voltage out of range",
    2: "overheating",
    3: "motor encoder error",
    4: "electrical shock (short circuit or too much current)",
    5: "overload (a sustained load beyond the motor's capacity)",
}
"""Hardware Error Status (70) bits. Any of them turns the motor's torque off until a reboot."""


def describe_hardware_error(bits: int) -> str:
    """The set bits of Hardware Error Status as words (``"none"`` when 0)."""
    names = [text for bit, text in HARDWARE_ERRORS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERRORS)
    if unknown:
        names.append(f"unknown bits 0x{unknown:02x}")
    return ", ".join(names) or "none"
