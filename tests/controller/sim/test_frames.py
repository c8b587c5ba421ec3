"""The in-process frame source of a lockstep robot: which frames it draws at once, which only
when asked, and that both give the same pixels."""

from __future__ import annotations

import numpy as np
import pytest

from bivla.messages import Frame, FrameEncoding
from services.controller.sim.frames import FrameSettings, FrameSource
from services.simulator.tasks import make_task
from services.simulator.workcell import Workcell

SETTINGS = FrameSettings(64, 36, FrameEncoding.RAW)


@pytest.fixture()
def cell() -> Workcell:
    cell = make_task("two-target").build_workcell()
    make_task("two-target").reset(cell, "up", seed=0)
    return cell


def run(cell: Workcell, eager, captures: int = 6, ask_at: tuple[int, ...] = ()) -> tuple:
    """Capture ``captures`` frames 10 ms apart (the ball moving), asking for the latest after
    the captures numbered in ``ask_at``, once the ball moved on again (as it does in the ticks
    before an observation); -> (published, asked-for frames, source)."""
    published: list[Frame] = []
    asked: list[dict[str, Frame]] = []
    source = FrameSource(cell, SETTINGS, published.append, asynchronous=False, eager=eager)
    pos = cell.ball().pos
    try:
        for i in range(captures):
            cell.set_ball("ball", pos + np.array([0.0, -0.01 * i, 0.0]))
            cell.forward()
            source.capture("ep")
            if i in ask_at:
                cell.set_ball("ball", pos + np.array([0.0, -0.01 * i - 0.005, 0.0]))
                cell.forward()
                asked.append(source.latest())  # drawn now, showing the capture's scene
    finally:
        source.close()
        cell.set_ball("ball", pos)
    return published, asked, source


def pixels(frame: Frame) -> np.ndarray:
    return np.frombuffer(frame.data, np.uint8)


def test_by_default_every_frame_is_drawn_and_published(cell: Workcell) -> None:
    published, _, source = run(cell, eager=None)
    assert [f.seq for f in published if f.camera == "overhead"] == list(range(6))
    assert source.rendered == 6


def test_frames_not_wanted_are_drawn_only_when_asked_for_with_the_same_pixels(cell) -> None:
    everything, _, _ = run(cell, eager=None)
    published, asked, source = run(cell, eager=lambda seq: seq % 4 == 0, ask_at=(2, 3, 5))
    # eager 0 and 4; 2 and 5 drawn when asked; at 3 the frame of 3 is drawn (the newest)
    assert sorted({f.seq for f in published}) == [0, 2, 3, 4, 5]
    assert source.rendered == 5
    assert [{f.seq for f in a.values()} for a in asked] == [{2}, {3}, {5}]
    drawn_all = {(f.camera, f.seq): pixels(f) for f in everything}
    for frame in published:
        np.testing.assert_array_equal(pixels(frame), drawn_all[(frame.camera, frame.seq)])


def test_asking_twice_draws_once_and_a_reset_drops_the_frame_not_drawn(cell) -> None:
    published: list[Frame] = []
    source = FrameSource(
        cell, SETTINGS, published.append, asynchronous=False, eager=lambda s: False
    )
    try:
        assert source.available() == 0 and source.latest() == {}
        source.capture("ep")
        assert source.available() == 2 and published == []
        first, again = source.latest(), source.latest()
        assert first == again and len(published) == 2 and source.rendered == 1
        source.capture("ep")
        source.forget()  # the scene was reset before the frame was drawn
        assert source.available() == 0 and source.latest() == {}
        assert source.rendered == 1
    finally:
        source.close()
