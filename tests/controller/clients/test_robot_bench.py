"""`bivla bench robot` end to end: its own router, replay policy and realtime robot processes."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from loopback import free_port

from bivla.robot_client import EpisodeResult, RobotRefused
from services.controller.clients.bench import DEMO_SEED, run_episodes


@pytest.mark.slow
def test_bench_robot_replays_the_demo_on_its_own_scene_and_reports_every_figure() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "bench", "robot", "--seconds", "6", "--json",
         "--port", str(free_port())],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert report["loop"]["ticks"] > 5000  # 6 s at 1 kHz, plus the settle
    assert set(report["loop"]) >= {"lateness_median_us", "lateness_p99_us", "late_share",
                                   "longest_miss_run"}  # fmt: skip
    subscriber = report["subscriber"]
    assert subscriber["samples"] > 5000 and subscriber["lost"] == 0
    assert subscriber["frames"] > 0 and subscriber["latency_ms"]["median"] > 0
    assert report["chunk_round_trip_ms"]["count"] > 0
    # what the OS did to the loop, to tell the causes of late ticks apart
    assert set(report["loop_thread"]) == {"minor_faults", "major_faults", "voluntary_switches",
                                          "involuntary_switches"}  # fmt: skip
    steal = report["cpu_steal_share"]
    assert steal and all(0 <= share <= 1 for share in steal.values())
    # Every episode resets to the scene the replayed demonstration was recorded on, so none
    # is refused or faults (replaying it on other scenes used to hit the safety limits).
    assert report["episodes"] and not {"refused", "fault"} & set(report["episodes"]), report


class _FakeRobot:
    """A RobotClient stand-in: each episode takes 0.02 s; the second start is refused."""

    def __init__(self) -> None:
        self.resets: list[tuple[str, str, int]] = []
        self.cleared = 0

    def reset(self, task: str, condition: str, seed: int) -> None:
        self.resets.append((task, condition, seed))

    def start(self, mode) -> str:
        if len(self.resets) == 2:
            raise RobotRefused("fault latched", code="fault")
        return f"ep{len(self.resets)}"

    def control(self, action) -> None:
        self.cleared += 1

    def wait(self, episode: str, timeout: float) -> EpisodeResult:
        time.sleep(0.02)
        return EpisodeResult(episode, outcome="success")


def test_every_bench_episode_resets_to_the_demonstrations_scene() -> None:
    robot = _FakeRobot()
    outcomes = run_episodes(robot, 0.5, lambda _text: None)
    assert len(robot.resets) >= 4  # ~25 on an idle machine: slack for a loaded one
    assert set(robot.resets) == {("two-target", "up", DEMO_SEED)}
    assert outcomes["refused"] == 1 and robot.cleared == 1
    assert outcomes["success"] == len(robot.resets) - 1
