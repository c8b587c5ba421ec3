"""The loop's side of the streamer process: joint records and snapshots out, frames back.

:class:`StreamerProcess` creates the shared block
(:mod:`services.controller.streaming.shared_state`), starts
``python -m services.controller.streaming.main`` on it and waits until it is ready.
:class:`StreamedOutputs` is the robot's :class:`~services.controller.robot.ports.Outputs` in
``realtime``: a joint sample costs the 1 kHz thread one record copy (a few microseconds);
events, which are rare, go to the in-process outbox. :class:`SharedFrameSource` replaces the
in-process renderer: ``capture`` writes the model's ``qpos`` for the streamer to render and
``latest`` reads back the newest encoded frames for the policy's observations.
Nothing here imports zenoh.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from multiprocessing import shared_memory

import numpy as np

from bivla.bus.config import BusSettings
from bivla.keys import CAMERAS
from bivla.messages import Event, Frame, JointSample
from services.controller.sim.frames import FrameSettings
from services.controller.streaming.shared_state import (
    EPISODE_SLOTS,
    JOINT_WORDS,
    MODES,
    RECORD,
    Layout,
    SharedState,
    SharedStateError,
    _Header,
)

RING_TICKS = 16_384
"""Joint records the ring holds (16 s at 1 kHz) before a stalled streamer loses samples."""
READY_TIMEOUT_S = 60.0

_TIME, _SEQ, _MODE = JOINT_WORDS["time"], JOINT_WORDS["seq"], JOINT_WORDS["mode"]
_SLOT, _WALL = JOINT_WORDS["episode_slot"], JOINT_WORDS["wall_time"]
_LEADER = slice(JOINT_WORDS["leader"], JOINT_WORDS["leader"] + 15)
_FOLLOWER = slice(JOINT_WORDS["follower"], JOINT_WORDS["follower"] + 15)


def child_bus_env(bus: BusSettings) -> dict[str, str]:
    """``BIVLA_ZENOH_*`` for the streamer: a client of the robot's router, or, when the robot
    is a peer or router itself, a peer connecting to what the robot connects to and listens on
    (it must not listen on the robot's own endpoints)."""
    mode = "client" if bus.mode == "client" else "peer"
    connect = bus.connect if mode == "client" else [*bus.connect, *bus.listen]
    return {
        "BIVLA_ZENOH_MODE": mode,
        "BIVLA_ZENOH_CONNECT": ",".join(connect),
        "BIVLA_ZENOH_LISTEN": "",
        "BIVLA_ZENOH_MULTICAST_SCOUTING": str(bus.multicast_scouting).lower(),
        "BIVLA_ZENOH_CONNECT_TIMEOUT_MS": str(bus.connect_timeout_ms),
    }


class EpisodeSlots:
    """Maps episode ids to the small slot numbers a record carries (0 = no episode)."""

    def __init__(self, state: SharedState) -> None:
        self._state = state
        self._slots: dict[str, int] = {}
        self._next = 0

    def slot(self, episode: str | None) -> int:
        if episode is None:
            return 0
        slot = self._slots.get(episode)
        if slot is None:
            slot = self._next % EPISODE_SLOTS + 1
            self._next += 1
            self._slots = {k: v for k, v in self._slots.items() if v != slot}
            self._state.set_episode(slot, episode)
            self._slots[episode] = slot
        return slot


class StreamedOutputs:
    """Outputs of a realtime robot: joints into the shared ring, events to ``event``."""

    def __init__(self, state: SharedState, slots: EpisodeSlots, event: Callable[[Event], None]):
        self._state, self._slots, self._event = state, slots, event
        self._mode_index = {mode: float(i) for i, mode in enumerate(MODES)}
        self._record = np.zeros(RECORD)

    def joints(self, sample: JointSample) -> None:
        r = self._record
        r[_TIME], r[_SEQ], r[_MODE] = sample.time, sample.seq, self._mode_index[sample.mode]
        r[_SLOT], r[_WALL] = self._slots.slot(sample.episode), sample.wall_time
        r[_LEADER] = sample.leader.ravel()
        r[_FOLLOWER] = sample.follower.ravel()
        self._state.push(r)

    def frame(self, frame: Frame) -> None:
        raise SharedStateError("frames of a realtime robot are published by its streamer")

    def event(self, event: Event) -> None:
        self._event(event)


class SharedFrameSource:
    """The robot's frame source when a streamer renders (same interface as
    :class:`~services.controller.sim.frames.FrameSource`)."""

    def __init__(self, state: SharedState, slots: EpisodeSlots, workcell, settings: FrameSettings):
        self.settings = settings
        self._state, self._slots, self._workcell = state, slots, workcell
        # Frame seqs run on across scenes, so frames of an earlier scene (still in the slots)
        # are told apart from this one's: they are older than ``_first``.
        self._seq = self._first = state.word(_Header.NEXT_FRAME)
        self._cache: dict[str, Frame] = {}

    def capture(self, episode: str | None) -> None:
        """Hand the present ``qpos`` to the streamer (call once per camera period)."""
        data, slot = self._workcell.data, self._slots.slot(episode)
        self._state.write_snapshot(data.qpos, float(data.time), self._seq, slot)
        self._seq += 1
        self._state.set_word(_Header.NEXT_FRAME, self._seq)

    def available(self) -> int:
        """How many cameras :meth:`latest` gives now."""
        return len(self.latest())

    def latest(self) -> dict[str, Frame]:
        """The newest frame of each camera rendered for this scene (empty before). Called every
        tick: a frame is copied out of the block only when its seq changed."""
        frames = {}
        for index, name in enumerate(CAMERAS):
            slot = self._state.frame_slot(index)
            cached = self._cache.get(name)
            if cached is None or slot.seq() != cached.seq:
                # a slot the streamer is writing keeps the frame before it for this tick
                cached = self._read(name, slot) or cached
            if cached is not None and cached.seq >= self._first:
                frames[name] = cached
        return frames

    def _read(self, name: str, slot) -> Frame | None:
        got = slot.read()
        if got is None:
            return None
        seq, t, payload = got
        s = self.settings
        frame = Frame(time=t, seq=seq, camera=name, encoding=s.encoding, width=s.width,
                      height=s.height, data=payload, episode=None)  # fmt: skip
        self._cache[name] = frame
        return frame

    def forget(self) -> None:
        """The scene was reset: frames taken before now no longer show it."""
        self._first = self._seq

    def close(self) -> None:
        """Nothing to release: the streamer process outlives scenes."""


class StreamerProcess:
    """Owns the shared block and the streamer child; use as a context manager.

    Args:
        robot: robot id. settings: frame size/encoding. bus_env: ``BIVLA_ZENOH_*`` variables
            for the child's session. avoid_cpu: keep the streamer off this CPU (the loop's).
    """

    def __init__(
        self,
        robot: str,
        settings: FrameSettings,
        bus_env: Mapping[str, str],
        avoid_cpu: int | None = None,
    ) -> None:
        frame_bytes = settings.width * settings.height * 3 + 4096
        self.layout = Layout(RING_TICKS, frame_bytes, len(CAMERAS))
        self.robot, self.settings, self.bus_env = robot, settings, dict(bus_env)
        self.avoid_cpu = avoid_cpu
        self._shm: shared_memory.SharedMemory | None = None
        self.state: SharedState | None = None
        self.slots: EpisodeSlots | None = None
        self._process: subprocess.Popen | None = None
        self._final = (0, 0)

    def __enter__(self) -> StreamerProcess:
        self._shm = shared_memory.SharedMemory(create=True, size=self.layout.size)
        self.state = SharedState(self._shm.buf, self.layout, create=True)
        self.slots = EpisodeSlots(self.state)
        try:
            # stderr is the robot's: the streamer's log lines appear in the robot's log
            self._process = subprocess.Popen(self._command(), env={**os.environ, **self.bus_env})
            self._wait_ready()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _command(self) -> list[str]:
        s = self.settings
        avoid = ["--avoid-cpu", str(self.avoid_cpu)] if self.avoid_cpu is not None else []
        return [sys.executable, "-m", "services.controller.streaming.main", "--shm", self._shm.name,
                "--robot", self.robot, "--width", str(s.width), "--height", str(s.height),
                "--encoding", s.encoding.value, "--quality", str(s.quality),
                "--capacity", str(self.layout.capacity),
                "--frame-bytes", str(self.layout.frame_bytes),
                *avoid]  # fmt: skip

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self.state.word(_Header.READY):
            self.check()
            if time.monotonic() > deadline:
                raise SharedStateError(f"streamer not ready after {READY_TIMEOUT_S:.0f} s")
            time.sleep(0.02)

    def check(self) -> None:
        """Raise :class:`SharedStateError` if the streamer has exited (its log is above)."""
        process = self._process
        if process is not None and process.poll() is not None:
            raise SharedStateError(
                f"the robot's streamer process exited with code {process.returncode}; "
                "its last log lines are above"
            )

    def frame_source(self, workcell, task: str, settings: FrameSettings) -> SharedFrameSource:
        """A frame source for a new scene (the streamer recompiles ``task``'s model)."""
        self.state.set_task(task)
        return SharedFrameSource(self.state, self.slots, workcell, settings)

    def outputs(self, event: Callable[[Event], None]) -> StreamedOutputs:
        return StreamedOutputs(self.state, self.slots, event)

    @property
    def published(self) -> int:
        """Joint samples the streamer published (final after exit)."""
        return self.state.word(_Header.PUBLISHED) if self.state is not None else self._final[0]

    @property
    def lost(self) -> int:
        """Joint records overwritten before the streamer read them (final after exit)."""
        return self.state.lost if self.state is not None else self._final[1]

    def __exit__(self, *exc: object) -> None:
        try:
            if self._process is not None:
                self.state.set_word(_Header.CLOSED, 1)
                try:
                    self._process.wait(3.0)
                except subprocess.TimeoutExpired:
                    self._process.kill()
                    self._process.wait()
        finally:
            if self.state is not None:
                self._final = (self.published, self.lost)
                self.state.release()
                self.state = None
            if self._shm is not None:
                self._shm.close()
                self._shm.unlink()
