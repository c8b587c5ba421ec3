"""The recorder service over a real loopback Zenoh network, as a subprocess: round trip,
SIGKILL mid-episode and restart, SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rec_synthetic import episode_stream

from bivla import keys
from bivla.bus import open_session, request
from bivla.codec import decode, encode
from bivla.errors import BivlaError
from bivla.messages import Empty, EpisodeList, Frame, RecorderStatus
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.dataset.validate import validate
from services.recorder.dataset.video import decode_video
from services.recorder.episode.images import frame_to_rgb
from services.recorder.recording import rawlog

pytestmark = pytest.mark.network


class RecorderProcess:
    """``python -m services.recorder`` writing to ``root``, its log in ``root/../stderr.log``."""

    def __init__(self, bus_env: dict[str, str], root: Path) -> None:
        env = dict(
            bus_env,
            BIVLA_RECORDER_ROOT=str(root),
            BIVLA_RECORDER_GRACE_S="0.2",
            BIVLA_RECORDER_MCAP_CHUNK_KB="16",
        )
        self.log_path = root.parent / f"recorder-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "w")  # noqa: SIM115
        self.process = subprocess.Popen(
            [sys.executable, "-m", "services.recorder", "--log-level", "INFO"],
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def text(self) -> str:
        return self.log_path.read_text()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> float:
        start = time.monotonic()
        self.process.send_signal(sig)
        self.process.wait(timeout)
        self._log.close()
        return time.monotonic() - start


def wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            value = predicate()
        except BivlaError:
            value = None
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def status(session) -> RecorderStatus:
    return request(session, keys.RECORDER_STATUS, Empty(), RecorderStatus, timeout=0.5)


def episodes(session) -> list[str]:
    return request(session, keys.RECORDER_EPISODES, Empty(), EpisodeList, timeout=0.5).episodes


def publish(session, episode_id: str, start: int, ticks: int, outcome: str | None = "success"):
    """Publish a synthetic episode at about 5x real time; returns what was sent."""
    sent = []
    for key, message in episode_stream(episode_id, start, ticks, outcome=outcome):
        session.put(key, encode(message))
        sent.append((key, message))
        if key.endswith("gripper"):
            time.sleep(0.002)
    return sent


@pytest.mark.slow
def test_a_recorded_episode_reads_back_as_published(bus, bus_env, tmp_path: Path) -> None:
    root = tmp_path / "rec"
    recorder = RecorderProcess(bus_env, root)
    try:
        with open_session(bus) as session:
            wait_for(lambda: status(session), 30, "the recorder")
            time.sleep(0.3)
            sent = publish(session, "rt", 5000, 2000)
            # the next episode streams while the first one's videos are being encoded
            publish(session, "rt2", 8000, 1000)
            wait_for(lambda: episodes(session) == ["rt", "rt2"], 60, "both episodes written")
            # the counter is updated just after the episode list: wait for it as well
            final = wait_for(
                lambda: (s := status(session)).episodes_written == 2 and s, 10, "the count"
            )
        assert final.episodes_written == 2 and final.dropped == 0 and not final.recording
    finally:
        elapsed = recorder.stop()
    assert recorder.process.returncode == 0 and elapsed < 2.0, recorder.text()
    _check_round_trip(root, sent)


def _check_round_trip(root: Path, sent) -> None:
    messages, complete = rawlog.read_log(root / "raw/rt.mcap")
    assert complete and len(messages) == len(sent) == 1 + 2000 + 400 + 1
    for (key, message), logged in zip(sent, messages, strict=True):
        assert (logged.topic, decode(logged.payload)) == (key, message)
        assert logged.publish_time == round(message.time * 1e9) and logged.log_time > 0
    ds = Dataset(root / "dataset")
    assert validate(root / "dataset").ok
    episode, second = ds.episodes
    assert (second["length"], second["joints_1khz/length"]) == (100, 1000)
    joints = [m for k, m in sent if k == keys.joints()]
    record = ds.joints_1khz(episode).joints
    assert np.array_equal(record.seq, [m.seq for m in joints])
    assert np.array_equal(record.follower, np.stack([m.follower.ravel() for m in joints]))
    assert np.array_equal(record.leader, np.stack([m.leader.ravel() for m in joints]))
    table = ds.data(episode)
    assert table.num_rows == 200 and episode["length"] == 200
    rows = np.stack([m.follower.ravel() for m in joints[::10]]).astype(np.float32)
    assert np.array_equal(vectors(table.column("observation.state")), rows)
    for camera in keys.CAMERAS:
        frames = [m for k, m in sent if isinstance(m, Frame) and m.camera == camera]
        video = decode_video(ds.video_path(episode, f"observation.images.{camera}"))
        assert len(video) == len(frames) == 200
        original = np.stack([frame_to_rgb(f) for f in frames]).astype(float)
        assert np.abs(video.astype(float) - original).mean() < 2.0
    assert (episode["task_name"], episode["condition"], episode["outcome"]) == (
        "two_target",
        "up",
        "success",
    )


@pytest.mark.slow
def test_sigkill_mid_episode_then_restart_then_sigterm(bus, bus_env, tmp_path: Path) -> None:
    root = tmp_path / "rec"
    first = RecorderProcess(bus_env, root)
    with open_session(bus) as session:
        try:
            wait_for(lambda: status(session), 30, "the recorder")
            time.sleep(0.3)
            publish(session, "done", 1000, 300)
            wait_for(lambda: "done" in episodes(session), 30, "episode done")
            publish(session, "killed", 5000, 600, outcome=None)
            wait_for(lambda: status(session).episode == "killed", 10, "episode killed")
            time.sleep(0.3)
        finally:
            first.stop(signal.SIGKILL)
        assert (root / "raw/killed.mcap.part").exists()
        second = RecorderProcess(bus_env, root)
        try:
            wait_for(lambda: status(session), 30, "the restarted recorder")
            assert episodes(session) == ["done"]
            time.sleep(0.3)
            publish(session, "stopped", 9000, 300, outcome=None)
            wait_for(lambda: status(session).episode == "stopped", 10, "episode stopped")
        finally:
            elapsed = second.stop(signal.SIGTERM)
    assert "discarding partial episode killed" in second.text()
    assert (root / "raw/killed.mcap.discarded").exists()
    assert second.process.returncode == 0 and elapsed < 2.0, second.text()
    messages, complete = rawlog.read_log(root / "raw/stopped.incomplete.mcap")
    assert complete and len(messages) == 1 + 300 + 60
    report = validate(root / "dataset")
    assert report.ok and report.episodes == 1, report.problems
    assert not [p for p in (root / "dataset").rglob("*") if p.name.endswith(".tmp")]
    assert os.path.getsize(root / "raw/done.mcap") > 0
