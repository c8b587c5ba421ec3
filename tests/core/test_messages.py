"""Messages validate on construction: a message that exists is a valid message, every field
within its size bound."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from bivla.codec import decode, encode
from bivla.errors import DecodeError
from bivla.joints import STATE_DIM, STATE_NAMES
from bivla.messages import (
    MAX_BYTES,
    MAX_CHUNK_ROWS,
    MAX_EMBEDDING_DIM,
    MAX_ITEMS,
    MAX_PIXELS,
    MAX_STATE_ABS,
    MAX_TEXT,
    MAX_TEXTS,
    ActionChunk,
    ArraySpec,
    EmbedReply,
    EmbedRequest,
    Event,
    Frame,
    InvalidMessageError,
    JointSample,
    Observation,
    RobotMode,
    fit_text,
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


# -- size bounds: every field has one, checked on construction and so on decode -----------


def frame(**changes) -> Frame:
    values = dict(time=0, seq=0, camera="overhead", encoding="jpeg", width=4, height=2, data=b"")
    values.update(changes)
    return Frame(**values)


def observation(**changes) -> Observation:
    values = dict(robot="omx0", episode="e", seq=1, time=0.0, follower=np.zeros((3, 5)),
                  overhead=frame(), gripper=frame(camera="gripper"))  # fmt: skip
    values.update(changes)
    return Observation(**values)


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: observation(follower=np.full((3, 5), 1e300)), "at most 1e\\+06 in magnitude"),
        (lambda: observation(embedding=np.zeros(MAX_EMBEDDING_DIM + 1, np.float32)), "4097,"),
        (lambda: observation(robot="x" * (MAX_TEXT + 1)), "Observation.robot: 65537 char"),
        (lambda: observation(instruction="x" * (MAX_TEXT + 1)), "at most 65536"),
        (lambda: frame(width=4097, height=4096), "more than 16777216 pixels"),
        (lambda: frame(data=b"x" * (MAX_BYTES + 1)), "Frame.data: 50331649 bytes"),
        (
            lambda: ActionChunk(
                seq=0, time=0, dt=0.01, actions=np.zeros((MAX_CHUNK_ROWS + 1, 15)), model_id="m"
            ),
            r"exceeds the bounds \(100000,\)",
        ),
        (
            lambda: ActionChunk(
                seq=0, time=0, dt=0.01, actions=np.full((2, 15), -1e7), model_id="m"
            ),
            "got 1e\\+07",
        ),
        (lambda: EmbedRequest(texts=["a"] * (MAX_TEXTS + 1)), "1025 texts, at most 1024"),
        (lambda: EmbedRequest(texts=["a"] * (MAX_ITEMS + 1)), "65537 entries"),
        (
            lambda: EmbedReply(
                vectors=np.zeros((1, MAX_EMBEDDING_DIM + 1), np.float32),
                encoder="x",
                dim=MAX_EMBEDDING_DIM + 1,
            ),
            "exceeds the bounds",
        ),
        (lambda: event(detail={str(i): i for i in range(MAX_ITEMS + 1)}), "Event.detail: 65537"),
        (lambda: event(detail={"k": "x" * (MAX_TEXT + 1)}), r"Event.detail\['k'\]: 65537"),
        (lambda: event(reason="x" * (MAX_TEXT + 1)), "Event.reason"),
    ],
)
def test_every_field_kind_has_a_size_bound(build, words) -> None:
    with pytest.raises(InvalidMessageError, match=words):
        build()


def event(**changes) -> Event:
    return Event(time=0.0, wall_time=0.0, robot="omx0", kind="reset", **changes)


def test_values_at_the_bounds_are_accepted() -> None:
    observation(follower=np.full((3, 5), -MAX_STATE_ABS), embedding=np.zeros(4096, np.float32))
    frame(width=4096, height=4096, encoding="raw", data=bytes(MAX_PIXELS * 3))
    ActionChunk(seq=0, time=0, dt=0.01, actions=np.zeros((MAX_CHUNK_ROWS, 15)), model_id="m")
    EmbedRequest(texts=["x" * MAX_TEXT] * MAX_TEXTS)


def test_a_state_of_1e300_is_refused_at_decode_naming_the_field() -> None:
    wire = msgpack.unpackb(encode(observation()))
    wire["data"]["follower"]["data"] = np.full(15, 1e300, "<f8").tobytes()
    with pytest.raises(DecodeError, match=r"Observation.follower: values must be at most 1e\+06"):
        decode(msgpack.packb(wire, use_bin_type=True))


def test_an_array_spec_needs_a_bound_for_each_free_dimension() -> None:
    with pytest.raises(TypeError, match="one bound per free dimension"):
        ArraySpec("float32", (None, 4))


def test_fit_text_cuts_long_texts_only() -> None:
    assert fit_text("short", 10) == "short"
    assert fit_text("x" * 20, 10) == "x" * 7 + "..."
    assert len(fit_text("x" * (MAX_TEXT * 2))) == MAX_TEXT
