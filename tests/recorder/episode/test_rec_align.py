"""Rows of a dataset episode from 1 kHz joints and 100 Hz frames."""

from __future__ import annotations

import numpy as np
import pytest
import rec_synthetic as synthetic
from rec_helpers import buffer, start_tick

from bivla.keys import CAMERAS
from services.recorder.episode.align import align
from services.recorder.errors import EpisodeError


def test_rows_take_the_joint_sample_at_each_frame_time() -> None:
    b = buffer(0, ticks=200)
    ep = align(b.info, b.joint_record(), b.sorted_frames())
    assert ep.length == 20 and ep.missing_joints == 0
    for row in (0, 7, 19):
        tick = start_tick(0) + 10 * row
        assert ep.frame_time[row] == tick / 1000
        assert np.array_equal(ep.state[row], synthetic.state(tick, 1).reshape(-1))
        assert np.array_equal(ep.action[row], synthetic.state(tick, 0).reshape(-1))
    assert ep.images["overhead"].shape == (20, synthetic.HEIGHT, synthetic.WIDTH, 3)
    assert len(ep.joints) == 200
    assert np.array_equal(ep.frame_index, np.arange(200) // 10)
    assert b.info.instruction == "put ball upward" and b.info.outcome == "success"


def test_a_lost_joint_sample_falls_back_to_the_previous_one() -> None:
    b = buffer(0, ticks=100)
    lost = start_tick(0) + 30
    b.joints = [s for s in b.joints if s.seq != lost]
    ep = align(b.info, b.joint_record(), b.sorted_frames())
    assert ep.missing_joints == 1
    assert np.array_equal(ep.state[3], synthetic.state(lost - 1, 1).reshape(-1))


def test_frames_only_one_camera_has_are_dropped() -> None:
    b = buffer(0, ticks=100)
    b.frames["gripper"] = b.frames["gripper"][:-2]
    ep = align(b.info, b.joint_record(), b.sorted_frames())
    assert ep.length == 8
    assert {c: len(v) for c, v in ep.images.items()} == dict.fromkeys(CAMERAS, 8)


def test_an_episode_without_a_camera_is_refused() -> None:
    b = buffer(0, ticks=100)
    del b.frames["overhead"]
    with pytest.raises(EpisodeError, match="overhead"):
        align(b.info, b.joint_record(), b.sorted_frames())
