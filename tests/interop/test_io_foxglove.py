"""``bivla export mcap``: every channel of the output decodes through its own schema.

The reader is the mcap package's, with mcap-protobuf-support's decoder: it builds each message
class from the FileDescriptorSet stored in the file's schema record, not from bivla or the
foxglove_schemas_protobuf package, so what it decodes is what Foxglove would.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from io_helpers import events_of, raw_log
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bivla import keys
from bivla.cli.main import main
from bivla.codec import encode
from bivla.joints import JOINT_NAMES
from bivla.messages import Event, Frame, JointSample
from services.interop.cli import default_target
from services.interop.events import event_text
from services.interop.foxglove_mcap import convert
from services.recorder.recording import rawlog

SCHEMAS = {
    f"{keys.joints()}/leader": "foxglove.JointStates",
    f"{keys.joints()}/follower": "foxglove.JointStates",
    keys.camera("overhead"): "foxglove.CompressedImage",
    keys.camera("gripper"): "foxglove.CompressedImage",
    keys.events(): "foxglove.Log",
}


def _decoded(path: Path) -> list[tuple[str, str, int, object]]:
    """``(topic, schema name, log_time, decoded protobuf)`` of every message."""
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        return [
            (channel.topic, schema.name, message.log_time, proto)
            for schema, channel, message, proto in reader.iter_decoded_messages()
        ]


def _by_topic(decoded) -> dict[str, list]:
    result: dict[str, list] = {}
    for topic, _, _, proto in decoded:
        result.setdefault(topic, []).append(proto)
    return result


def test_every_channel_has_a_foxglove_protobuf_schema_and_decodes(tmp_path: Path) -> None:
    source, sent = raw_log(tmp_path)
    result = convert(source, tmp_path / "out.mcap")
    assert result.complete and result.skipped == 2  # the undecodable payload, the heartbeat
    with open(result.path, "rb") as handle:
        summary = make_reader(handle).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(SCHEMAS)
    for topic, channel in channels.items():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
        assert schema.name == SCHEMAS[topic] and schema.data  # the FileDescriptorSet
    decoded = _decoded(result.path)
    assert all(name == SCHEMAS[topic] for topic, name, _, _ in decoded)
    sent_count = Counter(key for key, _ in sent)
    count = Counter(topic for topic, _, _, _ in decoded)
    joints = sent_count[keys.joints()]
    assert count[f"{keys.joints()}/leader"] == count[f"{keys.joints()}/follower"] == joints
    assert count[keys.events()] == sent_count[keys.events()]
    assert count[keys.camera("overhead")] == sent_count[keys.camera("overhead")]
    assert dict(result.topics) == dict(count)


def test_joints_name_each_joint_with_angle_velocity_and_torque(tmp_path: Path) -> None:
    source, sent = raw_log(tmp_path)
    decoded = _decoded(convert(source, tmp_path / "out.mcap").path)
    samples = [m for _, m in sent if isinstance(m, JointSample)]
    topics = _by_topic(decoded)
    for arm in ("leader", "follower"):
        protos = topics[f"{keys.joints()}/{arm}"]
        for sample, proto in zip(samples, protos, strict=True):
            assert [j.name for j in proto.joints] == list(JOINT_NAMES)
            got = np.array([[j.position, j.velocity, j.effort] for j in proto.joints]).T
            np.testing.assert_array_equal(got, getattr(sample, arm))
            assert proto.timestamp.ToNanoseconds() == round(sample.time * 1e9)
    times = [t for topic, _, t, _ in decoded if topic.endswith("/leader")]
    assert times == [round(s.time * 1e9) for s in samples]  # log_time is simulation time


def test_frames_keep_their_jpeg_bytes_and_events_become_log_lines(tmp_path: Path) -> None:
    source, sent = raw_log(tmp_path)
    topics = _by_topic(_decoded(convert(source, tmp_path / "out.mcap").path))
    frames = [m for k, m in sent if isinstance(m, Frame) and k == keys.camera("gripper")]
    images = topics[keys.camera("gripper")]
    assert [i.data for i in images] == [f.data for f in frames]
    assert {i.format for i in images} == {"jpeg"} and {i.frame_id for i in images} == {"gripper"}
    logs = topics[keys.events()]
    events: list[Event] = events_of(sent)
    assert [entry.message for entry in logs] == [event_text(e) for e in events]
    assert logs[0].message.startswith("episode_started ") and "condition=up" in logs[0].message
    assert logs[-1].message == "episode_ended outcome=success"
    assert {entry.name for entry in logs} == {"bivla/omx0"}


def test_metadata_is_copied_and_a_cut_log_converts_up_to_its_last_chunk(tmp_path: Path) -> None:
    source, _ = raw_log(tmp_path, ticks=2000)
    with open(convert(source, tmp_path / "out.mcap").path, "rb") as handle:
        metadata = {m.name: m.metadata for m in make_reader(handle).iter_metadata()}
    assert metadata["episode"] == {"episode_id": "ep0"}
    assert metadata["episode_end"] == {"outcome": "success"}
    full = sum(convert(source, tmp_path / "out.mcap").topics.values())
    cut = tmp_path / "cut.mcap.part"
    data = source.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    result = convert(cut, tmp_path / "cut.foxglove.mcap")
    assert not result.complete
    assert 0 < len(_decoded(result.path)) == sum(result.topics.values()) < full


def test_the_command_writes_beside_each_log(tmp_path: Path, capsys) -> None:
    first, _ = raw_log(tmp_path, "a")
    second, _ = raw_log(tmp_path, "b")
    assert main(["export", "mcap", str(first), str(second)]) == 0
    for log in (first, second):
        target = default_target(log)
        assert target.name == log.name.removesuffix(rawlog.DONE) + ".foxglove.mcap"
        assert _decoded(target)
    assert "skipped 2" in capsys.readouterr().out
    assert main(["export", "mcap", str(first), str(second), "--out", "x.mcap"]) == 2


def test_a_raw_frame_becomes_a_foxglove_raw_image(tmp_path: Path) -> None:
    pixels = np.arange(4 * 2 * 3, dtype=np.uint8).tobytes()
    frame = Frame(time=0.5, seq=0, camera="overhead", encoding="raw", width=4, height=2,
                  data=pixels, episode="e")  # fmt: skip
    log = rawlog.EpisodeLog(tmp_path, "e")
    log.write(keys.camera("overhead"), frame.TYPE, encode(frame), 0, 500_000_000)
    ((_, schema, time, proto),) = _decoded(convert(log.close(True), tmp_path / "o.mcap").path)
    assert schema == "foxglove.RawImage" and time == 500_000_000
    assert (proto.width, proto.height, proto.step, proto.encoding) == (4, 2, 12, "rgb8")
    assert proto.data == pixels
