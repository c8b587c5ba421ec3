"""The recorder's logic without a network: routing, finishing, recovery, only_success."""

from __future__ import annotations

import logging
import shutil
import time
from pathlib import Path

import pytest
from rec_synthetic import episode_stream, joint

from bivla.codec import encode
from services.recorder.dataset.reader import Dataset
from services.recorder.dataset.validate import validate
from services.recorder.errors import StorageError
from services.recorder.recording import rawlog, recovery
from services.recorder.recording.recorder import Recorder
from services.recorder.recording.settings import RecorderSettings


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def settings(root: Path, **extra) -> RecorderSettings:
    return RecorderSettings(root=root, grace_s=0.2, **extra)


def feed(recorder: Recorder, episode_id: str, start: int, ticks: int, **kwargs) -> int:
    count = 0
    for key, message in episode_stream(episode_id, start, ticks, **kwargs):
        recorder.on_message(key, message, time.time())
        count += 1
    return count


def test_an_episode_is_finished_after_the_grace_period(tmp_path: Path) -> None:
    clock = Clock()
    recorder = Recorder(settings(tmp_path), clock)
    sent = feed(recorder, "a", 1000, 300)
    recorder.poll()
    assert recorder.status().recording and recorder.status().episode == "a"
    clock.now += 0.3
    recorder.poll()
    assert not recorder.status().recording
    assert recorder.background.wait_idle(30)
    recorder.on_message("bivla/omx0/joints", joint(1400, "a"), time.time())
    assert recorder.late == 1
    recorder.close()
    messages, complete = rawlog.read_log(tmp_path / "raw/a.mcap")
    assert complete and len(messages) == sent
    assert recorder.episode_ids() == ["a"] and validate(tmp_path / "dataset").ok
    assert recorder.status().episodes_written == 1


def test_only_success_keeps_failures_in_the_raw_log_only(tmp_path: Path) -> None:
    clock = Clock()
    recorder = Recorder(settings(tmp_path, only_success=True), clock)
    feed(recorder, "bad", 1000, 200, outcome="dropped")
    feed(recorder, "good", 3000, 200)
    clock.now += 1
    recorder.poll()
    assert recorder.background.wait_idle(30)
    recorder.close()
    assert [e["episode_id"] for e in Dataset(tmp_path / "dataset").episodes] == ["good"]
    assert (tmp_path / "raw/bad.mcap").exists() and recorder.background.skipped == 1
    assert rawlog.log_outcome(tmp_path / "raw/bad.mcap") == "dropped"
    again = Recorder(settings(tmp_path, only_success=True))  # the failure is not re-read
    assert again.background.pending == 0 and again.background.skipped == 0
    again.close()


def test_a_logged_episode_missing_from_the_dataset_is_rebuilt_at_start(tmp_path: Path) -> None:
    log = rawlog.EpisodeLog(tmp_path / "raw", "lost")
    for n, (key, message) in enumerate(episode_stream("lost", 1000, 200)):
        log.write(key, message.TYPE, encode(message), n, n)
    log.close(complete=True)
    recorder = Recorder(settings(tmp_path))
    assert recorder.background.wait_idle(30)
    recorder.close()
    assert recorder.episode_ids() == ["lost"]


def test_a_partial_log_is_recovered_if_it_ended_else_discarded(tmp_path: Path, caplog) -> None:
    for episode_id, outcome in (("ended", "success"), ("cut", None)):
        log = rawlog.EpisodeLog(tmp_path / "raw", episode_id)
        for n, (key, message) in enumerate(episode_stream(episode_id, 1000, 200, outcome=outcome)):
            log.write(key, message.TYPE, encode(message), n, n)
        log.close(complete=True)
        path = tmp_path / f"raw/{episode_id}.mcap"
        path.rename(path.with_name(path.name + ".part"))
    with caplog.at_level(logging.WARNING):
        recorder = Recorder(settings(tmp_path))
        assert recorder.background.wait_idle(30)
        recorder.close()
    assert recorder.episode_ids() == ["ended"]
    assert (tmp_path / "raw/cut.mcap.discarded").exists()
    assert rawlog.read_log(tmp_path / "raw/ended.mcap")[1]
    assert "discarding partial episode cut" in caplog.text


def test_close_mid_episode_finishes_the_log_as_incomplete(tmp_path: Path) -> None:
    recorder = Recorder(settings(tmp_path))
    sent = feed(recorder, "mid", 1000, 200, outcome=None)
    recorder.close()
    messages, complete = rawlog.read_log(tmp_path / "raw/mid.incomplete.mcap")
    assert complete and len(messages) == sent
    assert recorder.episode_ids() == []


def test_a_silent_episode_is_abandoned(tmp_path: Path) -> None:
    clock = Clock()
    recorder = Recorder(settings(tmp_path, idle_timeout_s=5), clock)
    feed(recorder, "silent", 1000, 50, outcome=None)
    clock.now += 6
    recorder.poll()
    recorder.close()
    assert (tmp_path / "raw/silent.incomplete.mcap").exists()


def test_an_unwritable_root_fails_at_start(tmp_path: Path) -> None:
    (tmp_path / "root").write_text("a file, not a folder")
    with pytest.raises(StorageError, match="cannot write"):
        Recorder(settings(tmp_path / "root"))


def _killed_copy(root: Path, to: Path) -> Path:
    """What a SIGKILL of the recorder now would leave on disk: the files as they are."""
    shutil.copytree(root, to)
    return to


def test_an_episode_is_durable_as_soon_as_its_end_event_arrives(tmp_path: Path) -> None:
    clock = Clock()
    recorder = Recorder(settings(tmp_path / "live"), clock)  # 256 KiB chunks, 0.2 s grace
    sent = feed(recorder, "ended", 1000, 200)
    killed = _killed_copy(tmp_path / "live", tmp_path / "killed")  # killed within the grace
    recorder.close()
    again = Recorder(settings(killed))
    assert again.background.wait_idle(30)
    again.close()
    assert again.episode_ids() == ["ended"]
    messages, complete = rawlog.read_log(killed / "raw/ended.mcap")
    assert complete and len(messages) == sent
    assert not (killed / "raw/ended.mcap.part").exists() and validate(killed / "dataset").ok


class Crash(Exception):
    """Stands for a SIGKILL at one point of the code."""


def test_a_crash_while_a_partial_log_is_recovered_leaves_it_recoverable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    killed = tmp_path / "killed"
    log = rawlog.EpisodeLog(killed / "raw", "ended")
    stream = list(episode_stream("ended", 1000, 200))
    for n, (key, message) in enumerate(stream):
        log.write(key, message.TYPE, encode(message), n, n)
    log.sync()  # the end event is on disk, the recorder died in the grace period
    part, sent = log.path, len(stream)
    before = part.read_bytes()

    def crash(self, complete: bool, outcome: str | None = None) -> Path:
        raise Crash

    with monkeypatch.context() as patch:
        patch.setattr(rawlog.EpisodeLog, "close", crash)  # dies before the rebuilt log is done
        with pytest.raises(Crash):
            recovery.recover(killed / "raw", [])
    assert part.read_bytes() == before, "the partial log was changed before its copy was whole"
    found = recovery.recover(killed / "raw", [])
    assert [b.info.episode_id for b in found.to_write] == ["ended"] and not part.exists()
    messages, complete = rawlog.read_log(killed / "raw/ended.mcap")
    assert complete and len(messages) == sent
