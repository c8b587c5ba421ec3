"""``run_collection`` against a fake robot over a real loopback Zenoh network."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from rec_synthetic import episode_stream

from bivla import keys
from bivla.bus import RequestError, Service, open_session
from bivla.codec import encode
from bivla.messages import ControlReply, ControlRequest, RobotStatus
from services.policy.data.dabi import DabiDataset
from services.recorder.collection.collector import run_collection
from services.recorder.dataset.reader import Dataset
from services.recorder.dataset.validate import validate

pytestmark = pytest.mark.network


class FakeRobot:
    """Serves control/*; a started episode streams 0.3 s of synthetic data and fails when its
    seed is in ``failing``."""

    def __init__(self, session, failing: set[int]) -> None:
        self.session = session
        self.failing = failing
        self.scene: tuple[str, str, int] | None = None
        self.started = 0
        self.service = Service(session, "bivla/omx0/control/*", ControlRequest, self.handle)

    def handle(self, request: ControlRequest, key: str) -> ControlReply:
        action = key.rsplit("/", 1)[1]
        episode = None
        if action == "reset":
            self.scene = (request.task, request.condition, request.seed)
        elif action == "start":
            if self.scene is None:
                raise RequestError("reset first")
            self.started += 1
            episode = f"fake-{self.started:03d}"
            threading.Thread(target=self.stream, args=(episode, *self.scene)).start()
            self.scene = None
        status = RobotStatus(
            robot="omx0", mode="teleop", clock="lockstep", sim_time=0.0, episode=episode
        )
        return ControlReply(ok=True, action=action, status=status)

    def stream(self, episode: str, task: str, condition: str, seed: int) -> None:
        outcome = "dropped" if seed in self.failing else "success"
        start = 10_000 * self.started
        for key, message in episode_stream(episode, start, 300, condition, outcome):
            self.session.put(key, encode(message))
            if key == keys.camera("gripper"):
                time.sleep(0.001)


@pytest.mark.slow
def test_collect_keeps_only_successes_in_its_own_dataset(bus, tmp_path: Path) -> None:
    out = tmp_path / "demos"
    with open_session(bus) as session:
        robot = FakeRobot(session, failing={1})
        time.sleep(0.2)
        report = run_collection(
            bus, "omx0", ["two_target"], 2, out, seed=0, timeout=10, progress=False
        )
        robot.service.close()
    assert [(t.condition, t.seed) for t in report.kept] == [
        ("up", 0),
        ("up", 2),
        ("down", 1000),
        ("down", 1001),
    ]
    assert [(t.seed, t.outcome) for t in report.discarded] == [(1, "dropped")]
    assert "discarded 1 (1 dropped)" in report.summary()
    assert validate(out).ok
    ds = Dataset(out)
    assert [e["episode_id"] for e in ds.episodes] == [t.episode_id for t in report.kept]
    assert {e["outcome"] for e in ds.episodes} == {"success"}
    assert (out / "raw" / "fake-002.mcap").exists()  # the failure stays in the raw log
    assert len(DabiDataset([out], chunk_size=4, offsets=[0])) == 4 * 30
