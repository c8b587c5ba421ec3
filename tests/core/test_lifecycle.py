"""Start-up work a signal can cut short (:func:`bivla.lifecycle.unless_stopped`)."""

from __future__ import annotations

import threading
import time

import pytest

from bivla.errors import ConfigError
from bivla.lifecycle import START_POLL_S, unless_stopped


def test_the_work_s_result_comes_back() -> None:
    assert unless_stopped(threading.Event(), lambda: 42) == 42


def test_the_work_s_error_is_raised_in_the_caller() -> None:
    def fail() -> None:
        raise ConfigError("no checkpoint at /nowhere")

    with pytest.raises(ConfigError, match="/nowhere"):
        unless_stopped(threading.Event(), fail)


def test_a_stop_during_the_work_returns_at_once() -> None:
    stop, release = threading.Event(), threading.Event()
    threading.Timer(0.1, stop.set).start()
    begin = time.monotonic()
    try:
        assert unless_stopped(stop, lambda: release.wait(10)) is None
        took = time.monotonic() - begin
    finally:
        release.set()
    assert took < 0.1 + 4 * START_POLL_S
