"""The robot's Zenoh outbox over a real loopback network: it knows whether anyone takes the
camera frames (a lockstep robot then draws only the frames an observation needs)."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

from bivla import keys
from bivla.bus import BusSettings, open_session
from services.controller.transport import Outbox

pytestmark = pytest.mark.network


def settles(predicate: Callable[[], bool], timeout: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def test_frames_are_wanted_only_while_someone_subscribes_to_a_camera(bus: BusSettings) -> None:
    with open_session(bus) as robot_side, open_session(bus) as viewer:
        outbox = Outbox(robot_side, "omx7")
        try:
            joints = viewer.declare_subscriber(keys.joints("omx7"), lambda _s: None)
            time.sleep(0.3)  # long enough for a match to arrive, were it one
            assert not outbox.frames_wanted(), "a joint subscriber is not a camera viewer"
            # a viewer of one camera; a recorder, which takes everything of the robot
            for key in (keys.camera("gripper", "omx7"), keys.robot_wildcard("omx7")):
                taker = viewer.declare_subscriber(key, lambda _s: None)
                assert settles(outbox.frames_wanted), f"a subscriber to {key} was not noticed"
                taker.undeclare()
                assert settles(lambda: not outbox.frames_wanted()), f"{key}: leaving unnoticed"
            joints.undeclare()
        finally:
            outbox.close()
