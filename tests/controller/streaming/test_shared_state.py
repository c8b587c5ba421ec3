"""The shared block between the 1 kHz loop and the streamer (pure logic on a bytearray)."""

from __future__ import annotations

import numpy as np
import pytest

from bivla.messages import JointSample, RobotMode
from services.controller.streaming.loop_side import EpisodeSlots, StreamedOutputs
from services.controller.streaming.shared_state import (
    EPISODE_SLOTS,
    RECORD,
    Layout,
    SharedState,
    SharedStateError,
)


def block(capacity: int = 8, frame_bytes: int = 64) -> SharedState:
    layout = Layout(capacity, frame_bytes, 2)
    return SharedState(bytearray(layout.size), layout, create=True)


def record(seq: int) -> np.ndarray:
    r = np.zeros(RECORD)
    r[1] = seq
    return r


def test_records_come_out_in_order_once() -> None:
    state = block()
    for seq in range(5):
        state.push(record(seq))
    assert state.take(3)[:, 1].tolist() == [0, 1, 2]
    assert state.take(10)[:, 1].tolist() == [3, 4]
    assert len(state.take(10)) == 0
    assert state.lost == 0


def test_a_lapped_reader_skips_the_overwritten_records_and_counts_them() -> None:
    state = block(capacity=8)
    for seq in range(20):
        state.push(record(seq))
    # 7 newest kept (one slot of margin for the record being written)
    assert state.take(100)[:, 1].tolist() == list(range(13, 20))
    assert state.lost == 13


def test_snapshot_is_read_once_per_new_seq() -> None:
    state = block()
    assert state.read_snapshot(-1) is None
    qpos = np.arange(12.0)
    state.write_snapshot(qpos, 0.25, 0, slot=1)
    got = state.read_snapshot(-1)
    assert got is not None
    assert np.array_equal(got[0], qpos) and got[1:] == (0.25, 0, 1)
    assert state.read_snapshot(0) is None
    state.write_snapshot(qpos + 1, 0.26, 1, slot=0)
    assert state.read_snapshot(0)[2] == 1


def test_snapshot_larger_than_the_slot_is_refused() -> None:
    with pytest.raises(SharedStateError, match="nq=200"):
        block().write_snapshot(np.zeros(200), 0.0, 0, 0)


def test_frame_slot_round_trip_and_seq() -> None:
    slot = block(frame_bytes=16).frame_slot(1)
    assert slot.read() is None and slot.seq() == -1
    slot.write(7, 0.07, b"jpegdata")
    assert slot.read() == (7, 0.07, b"jpegdata") and slot.seq() == 7
    with pytest.raises(SharedStateError, match="17 bytes > slot of 16"):
        slot.write(8, 0.08, b"x" * 17)


def test_task_and_episode_names() -> None:
    state = block()
    assert state.task() == (0, "")
    state.set_task("three-ball")
    assert state.task() == (1, "three-ball")
    state.set_episode(3, "20261214T000000-two-target-up-s1-0001")
    assert state.episode(3) == "20261214T000000-two-target-up-s1-0001"
    assert state.episode(0) is None
    with pytest.raises(SharedStateError, match="longer than"):
        state.set_task("x" * 200)


def test_opening_a_foreign_or_short_block_fails() -> None:
    layout = Layout(8, 64, 2)
    with pytest.raises(SharedStateError, match="not a bivla robot block"):
        SharedState(bytearray(layout.size), layout, create=False)
    with pytest.raises(SharedStateError, match="needs"):
        SharedState(bytearray(10), layout, create=True)


def test_episode_slots_rotate_and_forget_the_oldest() -> None:
    state = block()
    slots = EpisodeSlots(state)
    assert slots.slot(None) == 0
    first = slots.slot("e0")
    assert slots.slot("e0") == first
    for i in range(1, EPISODE_SLOTS + 1):
        slots.slot(f"e{i}")
    # slot of e0 was reused by e8: asking for e0 again gives a fresh slot with its name
    again = slots.slot("e0")
    assert state.episode(again) == "e0"
    assert state.episode(slots.slot(f"e{EPISODE_SLOTS}")) == f"e{EPISODE_SLOTS}"


def test_streamed_outputs_write_a_sample_as_one_record() -> None:
    state = block()
    out = StreamedOutputs(state, EpisodeSlots(state), event=lambda e: None)
    leader, follower = np.arange(15.0).reshape(3, 5), -np.arange(15.0).reshape(3, 5)
    sample = JointSample(time=1.5, seq=42, mode=RobotMode.AUTONOMOUS, leader=leader,
                         follower=follower, episode="ep", wall_time=123.0)  # fmt: skip
    out.joints(sample)
    (r,) = state.take(5)
    assert r[0] == 1.5 and r[1] == 42 and r[4] == 123.0
    assert np.array_equal(r[5:20], leader.ravel()) and np.array_equal(r[20:35], follower.ravel())
    assert state.episode(int(r[3])) == "ep"
