"""Every message type round-trips through the codec; every kind of bad payload is refused."""

from __future__ import annotations

import contextlib

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bivla.codec import SCHEMA_VERSION, decode, encode
from bivla.errors import DecodeError
from bivla.messages import (
    ActionChunk,
    ControlAction,
    ControlReply,
    ControlRequest,
    EmbedReply,
    EmbedRequest,
    Empty,
    EpisodeList,
    ErrorReply,
    Event,
    Frame,
    Heartbeat,
    Instruction,
    InvalidMessageError,
    JointSample,
    Message,
    Observation,
    RecorderStatus,
    RobotStatus,
)


def joint_sample(**changes) -> JointSample:
    values = dict(
        time=0.25,
        seq=250,
        mode="teleop",
        leader=np.arange(15.0).reshape(3, 5),
        follower=-np.arange(15.0).reshape(3, 5),
        episode="ep-1",
    )
    values.update(changes)
    return JointSample(**values)


def frame(camera: str = "overhead") -> Frame:
    return Frame(
        time=0.01, seq=1, camera=camera, encoding="raw", width=4, height=2, data=bytes(range(24))
    )


def status() -> RobotStatus:
    return RobotStatus(
        robot="omx0",
        mode="hold",
        clock="lockstep",
        sim_time=1.0,
        task="two-target",
        condition="up",
        seed=3,
        phase="pick",
    )


def examples() -> list[Message]:
    """One instance of every registered message type."""
    vec = np.linspace(-1, 1, 8, dtype=np.float32)
    return [
        joint_sample(),
        frame(),
        Frame(
            time=0.0,
            seq=2,
            camera="gripper",
            encoding="jpeg",
            width=64,
            height=48,
            data=b"\xff\xd8jpeg",
        ),
        Event(
            time=1.0,
            wall_time=2.0,
            robot="omx0",
            kind="episode_ended",
            episode="e",
            outcome="success",
            detail={"task": "two-target", "seed": 1, "ok": True, "x": 0.5},
        ),
        ControlRequest(task="two-source", condition="down", seed=7),
        ControlRequest(text="put ball upward", embedding=vec, encoder="minilm"),
        ControlReply(ok=False, action=ControlAction.RESET, status=status(), error="unknown task"),
        status(),
        Instruction(id="i1", text="put ball upward", robot="omx0", wall_time=3.0),
        EmbedRequest(texts=["put ball upward", "pick ball downward"]),
        EmbedReply(vectors=np.ones((2, 8), np.float32), encoder="minilm", dim=8),
        Observation(
            robot="omx0",
            episode="e",
            seq=4,
            time=0.5,
            follower=np.zeros((3, 5)),
            overhead=frame(),
            gripper=frame("gripper"),
            instruction="put ball upward",
            embedding=vec,
            encoder="minilm",
        ),
        ActionChunk(seq=4, time=0.5, dt=0.01, actions=np.ones((20, 15)), model_id="m"),
        ErrorReply(code="bad_request", message="no"),
        Heartbeat(service="robot", instance="a", pid=1, seq=0, wall_time=1.0),
        RecorderStatus(recording=True, root="/data", episodes_written=2, episode="e"),
        EpisodeList(episodes=["a", "b"]),
        Empty(),
    ]


def test_examples_cover_every_registered_type() -> None:
    assert {m.TYPE for m in examples()} == set(Message.registry)


@pytest.mark.parametrize("message", examples(), ids=lambda m: m.TYPE)
def test_every_message_round_trips(message: Message) -> None:
    decoded = decode(encode(message), type(message))
    assert decoded == message
    assert type(decoded) is type(message)


def test_arrays_keep_dtype_shape_and_values() -> None:
    decoded = decode(encode(joint_sample()), JointSample)
    assert decoded.follower.dtype == np.float64
    assert decoded.follower.shape == (3, 5)
    np.testing.assert_array_equal(decoded.leader, np.arange(15.0).reshape(3, 5))


def test_arrays_travel_little_endian_raw_bytes() -> None:
    wire = msgpack.unpackb(encode(joint_sample()))
    assert wire["v"] == SCHEMA_VERSION and wire["type"] == "joint_sample"
    leader = wire["data"]["leader"]
    assert leader["dtype"] == "<f8" and leader["shape"] == [3, 5]
    assert leader["data"] == np.arange(15.0, dtype="<f8").tobytes()


def _wire(message: Message) -> dict:
    return msgpack.unpackb(encode(message))


def _pack(wire: dict) -> bytes:
    return msgpack.packb(wire, use_bin_type=True)


def bad_payloads() -> dict[str, tuple[bytes, str]]:
    good = encode(joint_sample())
    wrong_version = _wire(joint_sample()) | {"v": SCHEMA_VERSION + 1}
    unknown_type = _wire(joint_sample()) | {"type": "teleport"}
    wrong_shape = _wire(joint_sample())
    wrong_shape["data"]["leader"]["shape"] = [5, 3]
    short_data = _wire(joint_sample())
    short_data["data"]["leader"]["data"] = b"\x00" * 8
    wrong_dtype = _wire(joint_sample())
    wrong_dtype["data"]["leader"] = {
        "dtype": "<i8",
        "shape": [3, 5],
        "data": np.zeros(15, "<i8").tobytes(),
    }
    with_nan = _wire(joint_sample())
    with_nan["data"]["follower"]["data"] = np.full(15, np.nan).tobytes()
    missing = _wire(joint_sample())
    del missing["data"]["seq"]
    extra = _wire(joint_sample())
    extra["data"]["colour"] = "red"
    bad_enum = _wire(joint_sample())
    bad_enum["data"]["mode"] = "dance"
    bad_kind = _wire(joint_sample())
    bad_kind["data"]["seq"] = "seven"
    object_dtype = _wire(joint_sample())
    object_dtype["data"]["leader"]["dtype"] = "|O"
    return {
        "empty": (b"", "not a msgpack message"),
        "truncated": (good[: len(good) // 2], "incomplete"),
        "trailing": (good + b"\x00", "trailing"),
        "not a map": (msgpack.packb([1, 2, 3]), "not a bivla message"),
        "wrong version": (_pack(wrong_version), "schema version"),
        "unknown type": (_pack(unknown_type), "unknown message type"),
        "wrong shape": (_pack(wrong_shape), "expected shape"),
        "short data": (_pack(short_data), "bytes"),
        "wrong dtype": (_pack(wrong_dtype), "expected dtype float64"),
        "nan": (_pack(with_nan), "NaN"),
        "missing field": (_pack(missing), "missing field 'seq'"),
        "unknown field": (_pack(extra), "unknown field"),
        "bad enum": (_pack(bad_enum), "expected one of"),
        "bad kind": (_pack(bad_kind), "expected int"),
        "object dtype": (_pack(object_dtype), "unsupported array dtype"),
    }


@pytest.mark.parametrize("name", list(bad_payloads()))
def test_bad_payload_raises_decode_error_saying_why(name: str) -> None:
    payload, words = bad_payloads()[name]
    with pytest.raises(DecodeError, match=words):
        decode(payload)


def test_integers_beyond_64_bits_are_refused_before_sending() -> None:
    with pytest.raises(InvalidMessageError, match="64 bits"):
        Event(time=0.0, wall_time=0.0, robot="omx0", kind="reset", detail={"n": 2**64})


def test_expected_type_is_enforced() -> None:
    with pytest.raises(DecodeError, match="expected a 'frame' message, got 'joint_sample'"):
        decode(encode(joint_sample()), Frame)


@given(st.binary(max_size=512))
@settings(max_examples=300, deadline=None)
def test_random_bytes_never_raise_anything_but_decode_error(payload: bytes) -> None:
    with contextlib.suppress(DecodeError):
        decode(payload)


floats = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(
    time=floats,
    seq=st.integers(0, 2**62),
    leader=st.lists(floats, min_size=15, max_size=15),
    episode=st.none() | st.text(max_size=20),
)
@settings(max_examples=100, deadline=None)
def test_joint_samples_round_trip_bit_exact(time, seq, leader, episode) -> None:
    sample = joint_sample(
        time=time, seq=seq, leader=np.array(leader).reshape(3, 5), episode=episode
    )
    decoded = decode(encode(sample), JointSample)
    assert decoded.leader.tobytes() == sample.leader.tobytes()
    assert decoded.time == sample.time and decoded.episode == episode


@given(
    st.dictionaries(
        st.text(max_size=8),
        st.integers(-(2**63), 2**63) | st.text(max_size=8) | st.booleans() | floats,
        max_size=5,
    )
)
@settings(max_examples=50, deadline=None)
def test_event_details_round_trip(detail) -> None:
    event = Event(time=0.0, wall_time=0.0, robot="omx0", kind="reset", detail=detail)
    assert decode(encode(event), Event).detail == detail
