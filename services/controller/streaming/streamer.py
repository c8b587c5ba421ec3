"""What the robot's streamer process does, without the network: records -> joint samples,
snapshots -> rendered and encoded frames.

:class:`Streamer` polls the shared block (:mod:`services.controller.streaming.shared_state`); each
:meth:`Streamer.step` publishes every unread joint record as a
:class:`~bivla.messages.JointSample` and, when the loop wrote a new snapshot, renders both
cameras from it with the streamer's own copy of the model, publishes the frames and writes them
back for the loop's observations. The publish callbacks are injected (Zenoh in
:mod:`services.controller.streaming.main`, lists in tests).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from bivla.keys import CAMERAS
from bivla.messages import Frame, JointSample
from services.controller.sim.frames import FrameSettings, encode_frame
from services.controller.streaming.shared_state import (
    MODES,
    SharedState,
    _Header,
    joint_records,
)

BATCH = 1000
"""Joint records taken per step at most."""


class SceneRenderer(Protocol):
    """Renders a model state: ``render(qpos)`` -> camera role -> ``(H, W, 3)`` uint8."""

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]: ...
    def close(self) -> None: ...


class MujocoSceneRenderer:
    """The task's workcell, compiled again in this process, rendered at ``(height, width)``."""

    def __init__(self, task: str, height: int, width: int) -> None:
        from services.simulator.cameras import Cameras
        from services.simulator.tasks import make_task

        self.workcell = make_task(task).build_workcell()
        self.cameras = Cameras(self.workcell, size=(height, width))

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        self.workcell.data.qpos[:] = qpos
        self.workcell.kinematics()
        return {name: self.cameras.render(name) for name in CAMERAS}

    def close(self) -> None:
        self.cameras.close()


class Streamer:
    """Turns the loop's shared state into messages.

    Args:
        state: the shared block (opened, not created).
        settings: frame size and encoding.
        publish_joints: called with each :class:`JointSample`, in seq order.
        publish_frame: called with each :class:`Frame`.
        renderer: builds a :class:`SceneRenderer` for a task name.
    """

    def __init__(
        self,
        state: SharedState,
        settings: FrameSettings,
        publish_joints: Callable[[JointSample], None],
        publish_frame: Callable[[Frame], None],
        renderer: Callable[[str], SceneRenderer],
    ) -> None:
        self.state, self.settings = state, settings
        self._publish_joints, self._publish_frame = publish_joints, publish_frame
        self._make_renderer = renderer
        self._renderer: SceneRenderer | None = None
        self._scene = -1
        self._last_snapshot = -1
        self.published = 0

    def step(self) -> bool:
        """Publish what is new; ``True`` if there was anything."""
        published = self.publish_joints()
        return self.render_new() or published

    def publish_joints(self) -> bool:
        """Publish every unread joint record; ``True`` if there was any. May run on its own
        thread beside :meth:`render_new` (they share nothing), so a render never delays a
        joint sample."""
        records = self.state.take(BATCH)
        for sample in self._samples(joint_records(records)):
            self._publish_joints(sample)
        self.published += len(records)
        self.state.set_word(_Header.PUBLISHED, self.published)
        return len(records) > 0

    def _samples(self, records: np.ndarray) -> list[JointSample]:
        """``(n,)`` :data:`JOINT_RECORD` records -> their joint samples (read by column)."""
        times, walls = records["time"].tolist(), records["wall_time"].tolist()
        seqs = records["seq"].astype(np.int64).tolist()
        modes = records["mode"].astype(np.int64).tolist()
        slots = records["episode_slot"].astype(np.int64).tolist()
        leaders, followers = records["leader"], records["follower"]
        return [
            JointSample(
                time=times[i],
                seq=seqs[i],
                mode=MODES[modes[i]],
                leader=leaders[i],
                follower=followers[i],
                episode=self.state.episode(slots[i]),
                wall_time=walls[i],
            )
            for i in range(len(records))
        ]

    def render_new(self) -> bool:
        """Render, publish and write back the newest snapshot, if there is a new one."""
        scene, task = self.state.task()
        if scene == 0:
            return False
        if scene != self._scene:
            self.close()
            self._renderer = self._make_renderer(task)
            self._scene = scene
        snap = self.state.read_snapshot(self._last_snapshot)
        if snap is None:
            return False
        qpos, time_s, seq, slot = snap
        self._last_snapshot = seq
        images = self._renderer.render(qpos)
        episode = self.state.episode(slot)
        for index, name in enumerate(CAMERAS):
            frame = encode_frame(images[name], name, time_s, seq, episode, self.settings)
            self.state.frame_slot(index).write(seq, time_s, frame.data)
            self._publish_frame(frame)
        return True

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


IDLE_SLEEP_S = 0.0005
"""A pump with nothing to do sleeps this long (s) before it looks again."""


def pump(work: Callable[[], bool], done: Callable[[], bool]) -> None:
    """Call ``work`` until ``done()``; sleep :data:`IDLE_SLEEP_S` whenever it found nothing."""
    while not done():
        if not work():
            time.sleep(IDLE_SLEEP_S)


def run_pumps(
    render: Callable[[], bool], publish: Callable[[], bool], done: Callable[[], bool]
) -> None:
    """Pump ``publish`` (joints) on a thread and ``render`` on this one until ``done()``. When
    either raises, both stop and the error propagates: the process exits, and the robot's
    heartbeat (``StreamerProcess.check``) stops the robot with the reason, instead of a robot
    that runs on without frames beside a streamer stuck joining its other thread."""
    stop = threading.Event()
    failed: list[BaseException] = []

    def until() -> bool:
        return stop.is_set() or done()

    def joints() -> None:
        try:
            pump(publish, until)
        except BaseException as exc:  # handed to the main thread, re-raised there
            failed.append(exc)
            stop.set()

    thread = threading.Thread(target=joints, name="joint-pump")
    thread.start()
    try:
        pump(render, until)
    finally:
        stop.set()
        thread.join()
    if failed:
        raise failed[0]
