"""Shared fixtures of the simulator tests."""

from __future__ import annotations

import pytest

from services.simulator.tasks import make_task
from services.simulator.workcell import Workcell


@pytest.fixture(scope="module")
def two_target() -> Workcell:
    """A compiled Two-Target workcell, reset to ``up``, seed 0."""
    cell = make_task("two-target").build_workcell()
    make_task("two-target").reset(cell, "up", seed=0)
    return cell
