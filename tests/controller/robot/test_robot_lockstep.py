"""A lockstep robot: a reset settles a fixed number of ticks, then the scene waits for the start,
so the ticks between the commands (which depend on how fast they arrive) change nothing."""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator

import numpy as np

from bivla.messages import ActionChunk, ControlAction, ControlRequest, EventKind, RobotMode
from services.controller.robot.core import SETTLE_TICKS
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings
from services.controller.runtime.oscounters import ThreadCounters

TELEOP = ControlRequest(mode=RobotMode.TELEOP)


class Recorder:
    def __init__(self) -> None:
        self.samples: list = []
        self.events: list = []
        self.frames: list = []

    def joints(self, sample) -> None:
        self.samples.append(sample)

    def frame(self, frame) -> None:
        self.frames.append(frame)

    def event(self, event) -> None:
        self.events.append(event)


@contextlib.contextmanager
def lockstep_robot() -> Iterator[tuple[Robot, Recorder]]:
    """A lockstep robot whose outputs land in a :class:`Recorder`; closed after."""
    outputs = Recorder()
    robot = Robot(RobotSettings(clock="lockstep"), outputs)
    try:
        yield robot, outputs
    finally:
        robot.close()


def first_episode_ticks(idle_loops: int, ticks: int = 300) -> tuple[np.ndarray, int]:
    """Follower angles of the first ``ticks`` episode ticks of two-target/up seed 3, after the
    robot's loop ran ``idle_loops`` times between the reset and the start; and the start seq."""
    with lockstep_robot() as (robot, outputs):
        robot.execute(
            ControlAction.RESET, ControlRequest(task="two-target", condition="up", seed=3)
        )
        robot.run(threading.Event(), max_ticks=idle_loops)
        start_seq = robot.seq
        robot.execute(ControlAction.START, TELEOP)
        for _ in range(ticks):
            robot.tick()
    mine = [s for s in outputs.samples if s.episode is not None]
    return np.array([s.follower[0] for s in mine]), start_seq


def test_idle_loops_between_reset_and_start_do_not_change_the_episode() -> None:
    quick, quick_seq = first_episode_ticks(idle_loops=0)
    slow, slow_seq = first_episode_ticks(idle_loops=37)
    assert quick_seq == slow_seq, "an idle lockstep robot advanced its scene"
    assert quick_seq % 10 == 0, "the episode does not start on a camera frame"
    np.testing.assert_array_equal(quick, slow)


def test_a_reset_settles_a_fixed_number_of_ticks_on_a_camera_frame() -> None:
    with lockstep_robot() as (robot, outputs):
        robot.tick()  # seq no longer on a camera frame
        before = robot.seq
        robot.execute(ControlAction.RESET, ControlRequest(seed=1))
        settled = robot.seq - before
        assert SETTLE_TICKS <= settled < SETTLE_TICKS + 10 and robot.seq % 10 == 0
        assert len(outputs.samples) == robot.seq  # every settle tick was published


def test_a_run_keeps_what_the_os_did_to_the_loop_thread() -> None:
    with lockstep_robot() as (robot, _outputs):
        assert robot.loop_counters is None
        robot.run(threading.Event(), max_ticks=5)
        counters = robot.loop_counters
    if sys.platform.startswith("linux"):  # elsewhere /proc cannot say and it stays None
        assert isinstance(counters, ThreadCounters)


def test_an_idle_lockstep_robot_still_reports_mode_changes() -> None:
    with lockstep_robot() as (robot, outputs):
        robot.run(threading.Event(), max_ticks=3)
        robot.execute(ControlAction.ESTOP, ControlRequest())
        seq = robot.seq
        robot.run(threading.Event(), max_ticks=3)
        assert robot.seq == seq
        changed = [e for e in outputs.events if e.kind is EventKind.MODE_CHANGED]
        assert changed[-1].mode is RobotMode.FAULT


def test_a_waiting_lockstep_scene_resends_its_last_frames_outside_episodes() -> None:
    with lockstep_robot() as (robot, outputs):
        robot.execute(ControlAction.RESET, ControlRequest(seed=1))
        settled = list(robot.frames.latest().values())
        outputs.frames.clear()
        robot.run(threading.Event(), max_ticks=200)  # passes 0 and 100 re-send
    assert len(outputs.frames) == 2 * len(settled) == 4
    assert {f.seq for f in outputs.frames} == {f.seq for f in settled}
    assert all(f.episode is None for f in outputs.frames)


class AnsweringLink:
    """Keeps every observation; answers with a chunk that holds the follower where it is."""

    def __init__(self) -> None:
        self.observations: list = []

    def submit(self, observation, done) -> None:
        raise AssertionError("lockstep robots ask and wait")

    def request(self, observation, timeout) -> ActionChunk:
        self.observations.append(observation)
        rows = np.tile(np.concatenate([observation.follower[0], np.zeros(10)]), (50, 1))
        return ActionChunk(seq=observation.seq, time=observation.time, dt=0.01, actions=rows,
                           model_id="hold")  # fmt: skip


def autonomous_run(watched: bool, ticks: int = 350) -> tuple[list, Recorder, int]:
    """``ticks`` autonomous ticks of two-target/up seed 2 while ``frames_wanted`` says
    ``watched``; -> (observations, outputs, frames rendered)."""
    link, outputs = AnsweringLink(), Recorder()
    robot = Robot(RobotSettings(clock="lockstep"), outputs, link, frames_wanted=lambda: watched)
    try:
        robot.execute(ControlAction.RESET, ControlRequest(task="two-target", seed=2))
        robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))
        for _ in range(ticks):
            robot.tick()
        return link.observations, outputs, robot.frames.rendered
    finally:
        robot.close()


def test_frames_nobody_takes_are_drawn_only_for_observations_with_the_same_pixels() -> None:
    watched, watched_out, watched_drawn = autonomous_run(watched=True)
    lazy, lazy_out, lazy_drawn = autonomous_run(watched=False)
    assert len(lazy) == len(watched) >= 3
    for a, b in zip(watched, lazy, strict=True):
        assert (a.seq, a.time) == (b.seq, b.time)
        for camera in ("overhead", "gripper"):
            mine, theirs = getattr(a, camera), getattr(b, camera)
            assert (mine.seq, mine.data) == (theirs.seq, theirs.data), camera
        np.testing.assert_array_equal(a.follower, b.follower)
    episode = lambda out: {f.seq for f in out.frames if f.episode is not None}  # noqa: E731
    assert len(episode(watched_out)) >= 35  # every 10 ms of the 0.35 s
    asked = {f.seq for o in lazy for f in (o.overhead, o.gripper)}
    # published: only the frames observations asked for (the first one is the reset's last)
    assert {f.seq for f in lazy_out.frames} == asked
    assert lazy_drawn <= len(lazy) + 1 < watched_drawn


def test_joints_every_hands_on_one_sample_in_n_and_changes_no_tick() -> None:
    every = Recorder()
    robot = Robot(RobotSettings(clock="lockstep"), every, joints_every=50)
    try:
        robot.execute(
            ControlAction.RESET, ControlRequest(task="two-target", condition="up", seed=3)
        )
        robot.execute(ControlAction.START, TELEOP)
        for _ in range(300):
            robot.tick()
    finally:
        robot.close()
    angles, _ = first_episode_ticks(idle_loops=0)
    kept = [s for s in every.samples if s.episode is not None]
    assert kept and all(s.seq % 50 == 0 for s in kept)
    assert len(every.samples) == robot.seq // 50
    start = kept[0].seq - (robot.seq - 300)  # episode tick of the first kept sample
    np.testing.assert_array_equal(kept[0].follower[0], angles[start - 1])
