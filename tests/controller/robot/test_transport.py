"""The robot's Zenoh side over a real loopback network: the outbox knows whether anyone takes
the camera frames (a lockstep robot then draws only the frames an observation needs); the
policy link says which key went unanswered."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from bivla import keys
from bivla.bus import BusSettings, open_session
from bivla.errors import NoReplyError
from bivla.messages import Frame, Observation
from services.controller.robot.transport import Outbox, PolicyLink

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


def observation() -> Observation:
    frame = {"time": 0.0, "seq": 0, "encoding": "jpeg", "width": 16, "height": 16, "data": b""}
    return Observation(
        robot="omx7", episode="e", seq=1, time=0.0, follower=np.zeros((3, 5)),
        overhead=Frame(camera="overhead", **frame), gripper=Frame(camera="gripper", **frame),
    )  # fmt: skip


def test_no_policy_is_an_error_naming_the_key_and_the_timeout(bus: BusSettings) -> None:
    with open_session(bus) as session:
        link = PolicyLink(session, timeout=0.2)
        try:
            with pytest.raises(NoReplyError) as refused:
                link.request(observation(), 0.2)
            said: list = []
            link.submit(observation(), lambda chunk, error: said.append((chunk, error)))
            assert settles(lambda: said)
        finally:
            link.close()
    text = "no policy answered bivla/policy/chunk within 0.2 s (is a policy service running?)"
    assert str(refused.value) == text
    assert said == [(None, text)] and link.failures == 2
