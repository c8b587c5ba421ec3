"""The command queue between control requests and the loop thread."""

from __future__ import annotations

import pytest

from bivla.errors import RequestError
from bivla.messages import ControlAction, ControlRequest
from services.controller.runtime.command_queue import CommandQueue


def test_queued_commands_run_on_drain_and_deliver_results() -> None:
    queue = CommandQueue()
    future = queue.submit(ControlAction.STATUS, ControlRequest())
    assert queue.drain(lambda action, request: action.value) == 1
    assert future.result(0) == "status"


def test_a_closed_queue_refuses_queued_and_later_commands_at_once() -> None:
    queue = CommandQueue()
    queued = queue.submit(ControlAction.STATUS, ControlRequest())
    queue.close("the robot is shutting down")
    later = queue.submit(ControlAction.RESET, ControlRequest())
    for future in (queued, later):
        with pytest.raises(RequestError, match="shutting down") as refused:
            future.result(0)  # no wait: a requester would otherwise wait out its timeout
        assert refused.value.code == "unavailable"
    assert queue.drain(lambda action, request: pytest.fail("ran after close")) == 0
