"""The MCAP raw log: every message as received, readable after a crash up to its last chunk."""

from __future__ import annotations

from pathlib import Path

from rec_synthetic import episode_stream

from bivla import keys
from bivla.codec import decode, encode
from services.recorder.recording import rawlog


def _write(folder: Path, episode_id: str, ticks: int = 300) -> tuple[rawlog.EpisodeLog, list]:
    log = rawlog.EpisodeLog(folder, episode_id, chunk_kb=16)
    sent = []
    for n, (key, message) in enumerate(episode_stream(episode_id, 1000, ticks)):
        log.write(key, message.TYPE, encode(message), 10**9 + n, round(message.time * 1e9))
        sent.append((key, message))
    return log, sent


def test_a_log_holds_every_message_with_topic_and_times(tmp_path: Path) -> None:
    log, sent = _write(tmp_path, "run/7")
    assert log.path.name == "run_7.mcap.part"
    path = log.close(complete=True)
    assert path.name == "run_7.mcap" and not log.path.exists()
    messages, complete = rawlog.read_log(path)
    assert complete and len(messages) == len(sent)
    for (key, message), logged in zip(sent, messages, strict=True):
        assert logged.topic == key and logged.message_type == message.TYPE
        assert decode(logged.payload) == message
        assert logged.publish_time == round(message.time * 1e9)
    assert [m.log_time for m in messages] == [10**9 + n for n in range(len(sent))]


def test_a_log_cut_short_yields_its_complete_chunks(tmp_path: Path) -> None:
    log, sent = _write(tmp_path, "cut", ticks=1000)
    data = log.close(complete=True).read_bytes()
    cut = tmp_path / "cut2.mcap.part"
    cut.write_bytes(data[: len(data) // 2])
    messages, complete = rawlog.read_log(cut)
    assert not complete
    assert 0 < len(messages) < len(sent)
    assert [decode(m.payload) for m in messages] == [m for _, m in sent[: len(messages)]]


def test_an_incomplete_log_is_still_a_valid_file(tmp_path: Path) -> None:
    log, sent = _write(tmp_path, "stopped")
    path = log.close(complete=False)
    assert path.name == "stopped.incomplete.mcap"
    messages, complete = rawlog.read_log(path)
    assert complete and len(messages) == len(sent)


def test_sync_puts_every_message_so_far_in_the_file(tmp_path: Path) -> None:
    log = rawlog.EpisodeLog(tmp_path, "synced")  # 256 KiB chunks: nothing flushed by size
    sent = []
    for n, (key, message) in enumerate(episode_stream("synced", 1000, 100)):
        log.write(key, message.TYPE, encode(message), n, n)
        sent.append(message)
    assert rawlog.read_log(log.path)[0] == [], "the open chunk is still in memory"
    log.sync()
    killed = tmp_path / "killed.mcap.part"
    killed.write_bytes(log.path.read_bytes())  # what a SIGKILL now would leave
    messages, complete = rawlog.read_log(killed)
    assert not complete and [decode(m.payload) for m in messages] == sent
    log.write(keys.joints(), "joint_sample", encode(sent[1]), 10**6, 10**6)  # writing goes on
    messages, complete = rawlog.read_log(log.close(complete=True))
    assert complete and len(messages) == len(sent) + 1
