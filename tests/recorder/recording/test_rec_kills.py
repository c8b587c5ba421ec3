"""SIGKILL the recorder process 20 times in and around episodes: no finished episode is lost,
every partial one is recovered or discarded, the dataset validates."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from processes import ServiceProcess, client_env
from rec_synthetic import episode_stream

from bivla import keys
from bivla.bus import open_session, request
from bivla.codec import encode
from bivla.errors import BivlaError
from bivla.messages import Empty, EpisodeList, RecorderStatus
from services.recorder.dataset.validate import validate
from services.recorder.recording import rawlog, recovery
from services.recorder.storage import TMP_SUFFIX

pytestmark = [pytest.mark.network, pytest.mark.slow]
KILLS = 20
EPISODES_PER_RUN = 3
TICKS = 300  # 0.3 s of sim time: 300 joint samples, 30 frames per camera
FINISHED_S = 0.15
"""An episode whose end event was published this long before the kill has surely reached the
recorder (loopback): it has finished and must not be lost."""
DURABLE = re.compile(r"episode (\S+) ended \(.*\): its raw log is on disk")


class Publisher:
    """Publishes ``EPISODES_PER_RUN`` synthetic episodes on a thread (about 0.2 s each, 0.1 s
    apart), as the robot would; ``ended_at[id]`` is when each end event was put (monotonic,
    s)."""

    def __init__(self, session, run: int) -> None:
        self.ids = [f"k{run:02d}e{n}" for n in range(EPISODES_PER_RUN)]
        self.ended_at: dict[str, float] = {}
        self.ended = threading.Condition()
        self._session = session
        self._start_tick = run * 10_000
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        for n, episode_id in enumerate(self.ids):
            for key, message in episode_stream(episode_id, self._start_tick + 1000 * n, TICKS):
                self._session.put(key, encode(message))
                if key.endswith("gripper"):
                    time.sleep(0.006)
            with self.ended:
                self.ended_at[episode_id] = time.monotonic()
                self.ended.notify_all()
            time.sleep(0.1)

    def wait_end(self, episode_id: str, timeout: float = 10.0) -> float:
        with self.ended:
            self.ended.wait_for(lambda: episode_id in self.ended_at, timeout)
        return self.ended_at[episode_id]

    def join(self) -> None:
        self._thread.join(10)


def _status(session) -> RecorderStatus | None:
    try:
        return request(session, keys.RECORDER_STATUS, Empty(), RecorderStatus, timeout=0.5)
    except BivlaError:
        return None


def _episodes(session) -> list[str]:
    return request(session, keys.RECORDER_EPISODES, Empty(), EpisodeList, timeout=2).episodes


def _wait(predicate, timeout: float, what: str, recorder: ServiceProcess):
    deadline = time.monotonic() + timeout
    while not (value := predicate()):
        if time.monotonic() > deadline or not recorder.alive():
            raise AssertionError(f"timed out waiting for {what}:\n{recorder.text()}")
        time.sleep(0.05)
    return value


def _kill_moment(rng: np.random.Generator, publisher: Publisher, run: int) -> None:
    """Even runs: anywhere in the publishing; odd runs: 0 - 0.35 s after an episode's end
    event (inside the recorder's 0.3 s grace period, where episodes used to be lost)."""
    if run % 2 == 0:
        time.sleep(rng.uniform(0.0, 0.9))
        return
    ended = publisher.wait_end(publisher.ids[int(rng.integers(EPISODES_PER_RUN))])
    time.sleep(max(0.0, ended + rng.uniform(0.0, 0.35) - time.monotonic()))


def test_twenty_sigkills_lose_no_finished_episode(bus, router_endpoint, tmp_path: Path) -> None:
    rng = np.random.default_rng(27)
    root = tmp_path / "rec"
    env = client_env(router_endpoint, BIVLA_RECORDER_ROOT=str(root))
    finished: set[str] = set()
    published: set[str] = set()
    in_grace = 0
    with open_session(bus) as session:
        for run in range(KILLS):
            recorder = ServiceProcess("services.recorder", [], env, tmp_path / f"rec{run}.log")
            try:
                _wait(lambda: _status(session), 60, "the recorder", recorder)
                publisher = Publisher(session, run)
                _kill_moment(rng, publisher, run)
                killed_at = time.monotonic()
            finally:
                recorder.kill()
            publisher.join()
            published.update(publisher.ids)
            durable = set(DURABLE.findall(recorder.text()))
            surely = {e for e, t in publisher.ended_at.items() if t < killed_at - FINISHED_S}
            written = set(re.findall(r"episode (\S+) \(.*\) written as dataset", recorder.text()))
            in_grace += len((durable | surely) - written)
            finished |= durable | surely
        final = ServiceProcess("services.recorder", [], env, tmp_path / "final.log")
        try:
            _wait(lambda: _status(session), 60, "the last recorder", final)
            logged = {p.name[: -len(rawlog.DONE)] for p in rawlog.iter_logs(root / "raw", ".mcap")
                      if not p.name.endswith(rawlog.INCOMPLETE)}  # fmt: skip
            _wait(lambda: logged <= set(_episodes(session)), 120, "every logged episode", final)
            dataset = set(_episodes(session))
        finally:
            took = final.exit_after(signal.SIGTERM)
    lost = finished - dataset
    raw = root / "raw"
    discarded = {p.name[: -len(recovery.DISCARDED)] for p in raw.glob(f"*{recovery.DISCARDED}")}
    partial = published - finished
    print(f"\n{KILLS} kills: {len(published)} episodes published, {len(finished)} finished "
          f"({in_grace} not yet in the dataset when killed), {len(finished & dataset)} kept; "
          f"{len(partial)} partial: {len(partial & dataset)} recovered, "
          f"{len(partial & discarded)} discarded, "
          f"{len(partial - dataset - discarded)} never recorded")  # fmt: skip
    assert not lost, f"finished episodes lost: {sorted(lost)}"
    assert in_grace > 0, "no kill came between an episode's end and its dataset entry"
    assert not list(raw.glob(f"*{rawlog.PART}")), "a partial log was left unsettled"
    assert not dataset & discarded, "an episode both in the dataset and discarded"
    for episode_id in partial - dataset - discarded:  # killed before its first message landed
        assert not list(raw.glob(f"{episode_id}.*")), episode_id
    assert not [p for p in (root / "dataset").rglob("*") if p.name.endswith(TMP_SUFFIX)]
    report = validate(root / "dataset")
    assert report.ok and report.episodes == len(dataset), report.problems
    cli = subprocess.run([sys.executable, "-m", "bivla.cli.main", "dataset", "validate",
                          str(root / "dataset")], capture_output=True, text=True)  # fmt: skip
    assert cli.returncode == 0, cli.stdout + cli.stderr
    assert final.process.returncode == 0 and took < 2.0, final.text()
