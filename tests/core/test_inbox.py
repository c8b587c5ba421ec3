"""The callback -> worker hand-off: bounded, counted, drains on close."""

from __future__ import annotations

import threading

import pytest

from bivla.bus import Inbox, Overflow


def test_drop_oldest_keeps_the_newest_and_counts() -> None:
    inbox: Inbox[int] = Inbox(3)
    results = [inbox.push(i) for i in range(5)]
    assert results == [True, True, True, False, False]
    assert [inbox.pop(0) for _ in range(3)] == [2, 3, 4]
    assert inbox.stats.received == 5 and inbox.stats.dropped == 2


def test_reject_new_keeps_the_oldest() -> None:
    inbox: Inbox[int] = Inbox(2, Overflow.REJECT_NEW)
    assert [inbox.push(i) for i in range(3)] == [True, True, False]
    assert [inbox.pop(0), inbox.pop(0)] == [0, 1]


def test_close_wakes_a_waiting_worker_and_drains() -> None:
    inbox: Inbox[int] = Inbox(4)
    inbox.push(1)
    inbox.close()
    assert inbox.push(2) is False
    assert inbox.stats.dropped == 0 and inbox.stats.received == 1  # refused, not dropped
    assert inbox.pop(5) == 1
    assert inbox.pop(5) is None

    waiting: Inbox[int] = Inbox(1)
    got: list[int | None] = []
    worker = threading.Thread(target=lambda: got.append(waiting.pop(10)))
    worker.start()
    waiting.close()
    worker.join(2)
    assert not worker.is_alive() and got == [None]


def test_capacity_must_be_positive() -> None:
    with pytest.raises(ValueError, match="capacity"):
        Inbox(0)
