"""Two emulated OpenManipulator-X buses on pseudo-terminals, and the backend's settings for them."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from services.arms.emulator import DynamixelEmulator, emulated_calibration, emulated_pair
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


@pytest.fixture()
def buses() -> Iterator[Buses]:
    """Leader and follower emulators (IDs 11..15, XM430-W350, 4 Mbps), every motor at 2048."""
    with emulated_pair(ArmsSettings()) as pair:
        yield pair


@pytest.fixture()
def settings(buses: Buses) -> ArmsSettings:
    return settings_for(buses)


@pytest.fixture()
def calibration_file(tmp_path: Path) -> Path:
    from services.arms.calibration import save

    path = tmp_path / "calibration.json"
    save(emulated_calibration(), path)
    return path
