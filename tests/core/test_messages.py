"""Messages validate on construction: a message that exists is a valid message."""

from __future__ import annotations

import numpy as np
import pytest

from bivla.joints import STATE_DIM, STATE_NAMES
from bivla.messages import (
    ActionChunk,
    EmbedReply,
    EmbedRequest,
    Frame,
    InvalidMessageError,
    JointSample,
    RobotMode,
)


def sample(**changes) -> JointSample:
    values = dict(time=0.0, seq=0, mode="hold", leader=np.zeros((3, 5)), follower=np.zeros((3, 5)))
    values.update(changes)
    return JointSample(**values)


def test_enums_and_dtypes_are_normalised() -> None:
    s = sample(leader=np.zeros((3, 5), np.float32), mode="teleop")
    assert s.mode is RobotMode.TELEOP
    assert s.leader.dtype == np.float64
    listed = sample(follower=[[1, 2, 3, 4, 5]] * 3, seq=np.int64(7), time=np.float32(0.5))
    assert listed.follower.dtype == np.float64 and listed.follower.shape == (3, 5)
    assert type(listed.seq) is int and type(listed.time) is float


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"leader": np.zeros((3, 4))}, r"JointSample.leader: expected shape float64\[3, 5\]"),
        ({"leader": np.full((3, 5), np.nan)}, "NaN"),
        ({"time": float("inf")}, "finite"),
        ({"time": float("nan")}, "finite"),
        ({"seq": 2**64}, "does not fit in 64 bits"),
        ({"seq": 1.5}, "expected int"),
        ({"seq": True}, "expected int"),
        ({"mode": "sleep"}, "expected one of hold, teleop, autonomous, fault"),
        ({"leader": np.zeros((3, 5), complex)}, "expected dtype float64"),
    ],
)
def test_invalid_fields_are_refused_with_the_field_named(changes, words) -> None:
    with pytest.raises(InvalidMessageError, match=words):
        sample(**changes)


def test_raw_frame_size_must_match_its_bytes() -> None:
    with pytest.raises(InvalidMessageError, match="needs 24 bytes, got 23"):
        Frame(time=0, seq=0, camera="overhead", encoding="raw", width=4, height=2, data=b"x" * 23)


def test_chunk_needs_rows_and_a_positive_dt() -> None:
    with pytest.raises(InvalidMessageError, match="dt > 0"):
        ActionChunk(seq=0, time=0, dt=0.0, actions=np.zeros((3, 15)), model_id="m")
    with pytest.raises(InvalidMessageError, match="shape"):
        ActionChunk(seq=0, time=0, dt=0.01, actions=np.zeros((3, 14)), model_id="m")


def test_embed_messages_check_their_sizes() -> None:
    with pytest.raises(InvalidMessageError, match="at least one text"):
        EmbedRequest(texts=[])
    with pytest.raises(InvalidMessageError, match="dim says 4"):
        EmbedReply(vectors=np.zeros((1, 3), np.float32), encoder="x", dim=4)


def test_replace_validates_too() -> None:
    with pytest.raises(InvalidMessageError):
        sample().replace(seq=-0.5)
    assert sample().replace(seq=9).seq == 9


def test_state_names_follow_the_row_major_layout() -> None:
    assert len(STATE_NAMES) == STATE_DIM == 15
    assert STATE_NAMES[:2] == ("joint1.angle", "joint2.angle")
    assert STATE_NAMES[5] == "joint1.velocity" and STATE_NAMES[-1] == "gripper.torque"


def test_array_equality_is_elementwise() -> None:
    assert sample() == sample()
    assert sample() != sample(follower=np.ones((3, 5)))
