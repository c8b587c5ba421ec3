"""The emulated OpenManipulator-X pair's settings for the arms tests (fixtures: conftest.py)."""

from __future__ import annotations

from pathlib import Path

from services.arms.emulator.bus import DynamixelEmulator
from services.arms.settings import ArmsSettings

Buses = tuple[DynamixelEmulator, DynamixelEmulator]
LATENCY_MS = 250.0
"""The SDK waits 2 x this + 2 ms for a status packet. On this project's loaded 2-core
machines a process stalls past 200 ms about once in 20 000 exchanges (bivla arms bench)."""


def settings_for(buses: Buses, calibration: Path | None = None, **overrides) -> ArmsSettings:
    """Settings for the emulated pair: the status timeout and the watchdog are longer than on
    a robot (see :data:`LATENCY_MS`) unless a test says otherwise."""
    leader, follower = buses
    values = {"latency_ms": LATENCY_MS, "bus_watchdog_ms": 1000, **overrides}
    return ArmsSettings(
        arms="dynamixel",
        leader_port=leader.path,
        follower_port=follower.path,
        calibration=calibration,
        **values,
    )
