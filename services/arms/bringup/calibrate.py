"""``bivla arms calibrate``: read both arms, torque off, in the zero pose (grippers closed) and
with the grippers open, and save the calibration file (:mod:`services.arms.calibration`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from services.arms.bus import ArmBus, arm_buses
from services.arms.calibration import Calibration, Counts, measure, save
from services.arms.dynamixel import ARMS, JOINTS
from services.arms.settings import ArmsSettings

STOCK_ZERO = 2048
FAR_COUNTS = 512
"""A joint this many counts (45 deg) from a stock arm's zero gets a warning."""


def _positions(buses: list[ArmBus]) -> list[Counts]:
    return [tuple(int(c) for c in bus.read_present()[0]) for bus in buses]  # type: ignore[misc]


def calibrate(settings: ArmsSettings, out: Path, wait: Callable[[str], None]) -> list[str]:
    """Torque off both arms, ``wait(instruction)`` for the user twice, read, save to ``out``.

    Returns warnings (joints far from a stock arm's zero: is the arm in the zero pose?).
    """
    buses = [bus.open() for bus in arm_buses(settings)]
    try:
        for bus in buses:
            bus.torque_off()
        wait("Move both arms to the zero pose (docs/hardware.md) with the grippers closed.")
        zero = _positions(buses)
        wait("Now open both grippers fully.")
        opened = _positions(buses)
    finally:
        for bus in buses:
            bus.close()
    arms = [measure(z, o[-1], (1, 1, 1, 1, 1)) for z, o in zip(zero, opened, strict=True)]
    save(Calibration(leader=arms[0], follower=arms[1]), out)
    return [
        f"{arm} {JOINTS[j]} reads {counts[j]}, {abs(counts[j] - STOCK_ZERO)} counts from a stock "
        "arm's zero: was it in the zero pose?"
        for arm, counts in zip(ARMS, zero, strict=True)
        for j in range(4)
        if abs(counts[j] - STOCK_ZERO) > FAR_COUNTS
    ]
