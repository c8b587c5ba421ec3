"""Two emulated OpenManipulator-X buses on pseudo-terminals, and the backend's settings for them."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from services.arms.emulator import DynamixelEmulator, emulated_calibration, emulated_pair
from services.arms.settings import ArmsSettings

Buses = tuple[DynamixelEmulator, DynamixelEmulator]


def settings_for(buses: Buses, calibration: Path | None = None, **overrides) -> ArmsSettings:
    """Settings for the emulated pair. A loaded 2-core machine can starve the emulator's
    thread past the SDK's 34 ms status timeout and a 100 ms watchdog: both are longer here
    unless a test says otherwise."""
    leader, follower = buses
    values = {"latency_ms": 100.0, "bus_watchdog_ms": 1000, **overrides}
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
