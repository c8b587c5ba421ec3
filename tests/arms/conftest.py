"""Two emulated OpenManipulator-X buses on pseudo-terminals, and the backend's settings for them."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from arms_helpers import Buses, settings_for

from services.arms.emulator.bus import emulated_calibration, emulated_pair
from services.arms.settings import ArmsSettings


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
