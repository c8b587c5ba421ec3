"""The shared-memory block between the 1 kHz loop and the robot's streamer process.

In ``realtime`` the loop process does physics and control only; everything else that costs
CPU (encoding and publishing 1000 joint samples/s, rendering and JPEG-encoding both cameras at
100 Hz) runs in a second process (:mod:`services.controller.streaming.main`) so that it never holds
the loop's GIL. They share one ``multiprocessing.shared_memory`` block of plain numbers and
bytes (nothing is pickled):

- a **joint ring**: one record per tick (:data:`JOINT_RECORD`, as float64 words), written by
  the loop and read by the streamer. The loop never waits: a streamer that falls a whole ring
  behind loses the oldest records, and counts them;
- a **snapshot** slot: the model's ``qpos`` at each camera period (seqlock-protected), which
  the streamer renders with its own copy of the model;
- a **frame** slot per camera: the newest encoded frame (seqlock-protected), which the loop
  reads back for the policy's observations;
- small tables: the scene's task name and the ids of recent episodes.

Nothing here imports zenoh or MuJoCo; both sides are unit-tested on a plain buffer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Final

import numpy as np

from bivla.errors import BivlaError
from bivla.messages import RobotMode

MAGIC: Final = 0x6269766C61_0001
"""'bivla' + layout version 1, the first header word."""
MODES: Final = tuple(RobotMode)
"""Mode index in a record -> mode."""
JOINT_RECORD: Final = np.dtype(
    [
        ("time", np.float64),  # sim time, s
        ("seq", np.float64),  # tick number
        ("mode", np.float64),  # index in MODES
        ("episode_slot", np.float64),  # 0 = no episode (see the episode slots)
        ("wall_time", np.float64),  # time.time(), s
        ("leader", np.float64, (3, 5)),  # JointSample.leader: angle, velocity, torque rows
        ("follower", np.float64, (3, 5)),
    ]
)
"""One joint sample in the ring: the one definition of the record both processes use."""
RECORD: Final = JOINT_RECORD.itemsize // 8
"""float64 words per joint record (35): the ring is ``(capacity, RECORD)`` float64."""
JOINT_WORDS: Final = {name: JOINT_RECORD.fields[name][1] // 8 for name in JOINT_RECORD.names}
"""Word offset of each field of :data:`JOINT_RECORD` (the loop writes a record through them:
plain indexing costs the 1 kHz thread less than field access)."""


def joint_records(words: np.ndarray) -> np.ndarray:
    """``(n, RECORD)`` float64 ring rows as ``(n,)`` :data:`JOINT_RECORD` records (a view)."""
    return np.ascontiguousarray(words).view(JOINT_RECORD).reshape(-1)


NQ_MAX: Final = 128
"""Largest ``model.nq`` a snapshot holds."""
EPISODE_SLOTS: Final = 8
NAME_BYTES: Final = 96
READ_TRIES: Final = 100
"""Spins (each yielding the CPU) a seqlock reader waits for a writer to finish before it gives
up for now. A writer preempted mid-write can hold a slot for milliseconds on a busy 2-vCPU
machine (seen: a realtime `bivla run`, robot, streamer and policy server on 2 vCPUs, lost its
streamer when this used to raise)."""


class SharedStateError(BivlaError):
    """The shared block is missing, of another layout, or the streamer stopped."""


class _Header:
    """Indices of the int64 header words."""

    MAGIC, CAPACITY, HEAD, TAIL, CLOSED, SCENE, SNAP_LOCK, READY = range(8)
    LOST, FRAME_BYTES, NEXT_FRAME, PUBLISHED = range(8, 12)
    WORDS = 16


@dataclass(frozen=True)
class Layout:
    """Byte offsets of each part of the block, from the ring capacity, frame capacity (bytes
    per camera) and camera count."""

    capacity: int
    frame_bytes: int
    cameras: int

    @property
    def header(self) -> int:
        return 0

    @property
    def task(self) -> int:
        return _Header.WORDS * 8

    @property
    def episodes(self) -> int:
        return self.task + NAME_BYTES

    @property
    def ring(self) -> int:
        return self.episodes + EPISODE_SLOTS * NAME_BYTES

    @property
    def snapshot(self) -> int:
        return self.ring + self.capacity * RECORD * 8

    @property
    def frames(self) -> int:
        return self.snapshot + (4 + NQ_MAX) * 8

    @property
    def frame_stride(self) -> int:
        """Per camera: 4 int64 (seqlock, seq, nbytes, spare) + 1 float64 time + data."""
        return 5 * 8 + self.frame_bytes

    @property
    def size(self) -> int:
        return self.frames + self.cameras * self.frame_stride


class SharedState:
    """Typed views over the block ``buffer`` (a ``SharedMemory.buf`` or a bytearray).

    Args:
        buffer: at least ``layout.size`` bytes.
        layout: where everything is.
        create: zero the block and write a fresh header (the loop's side); otherwise check
            the magic number. Zeroing writes every page now, so the loop's first pass through
            the ring is not one page fault every 15 ticks.
    """

    def __init__(self, buffer: memoryview | bytearray, layout: Layout, create: bool) -> None:
        if len(buffer) < layout.size:
            raise SharedStateError(f"shared block has {len(buffer)} bytes, needs {layout.size}")
        self.layout = layout
        self.header = np.ndarray((_Header.WORDS,), np.int64, buffer, layout.header)
        self._task = np.ndarray((NAME_BYTES,), np.uint8, buffer, layout.task)
        self._episodes = np.ndarray((EPISODE_SLOTS, NAME_BYTES), np.uint8, buffer, layout.episodes)
        self.ring = np.ndarray((layout.capacity, RECORD), np.float64, buffer, layout.ring)
        self.snap = np.ndarray((4 + NQ_MAX,), np.float64, buffer, layout.snapshot)
        self._frames = [
            _FrameSlot(buffer, layout.frames + i * layout.frame_stride, layout.frame_bytes)
            for i in range(layout.cameras)
        ]
        if create:
            np.frombuffer(buffer, np.uint8, layout.size)[:] = 0
            self.header[_Header.MAGIC] = MAGIC
            self.header[_Header.CAPACITY] = layout.capacity
            self.header[_Header.FRAME_BYTES] = layout.frame_bytes
        elif self.header[_Header.MAGIC] != MAGIC:
            raise SharedStateError("shared block is not a bivla robot block of layout 1")

    def release(self) -> None:
        """Drop every numpy view, so the underlying ``SharedMemory`` can be closed."""
        self.header = self.ring = self.snap = None  # type: ignore[assignment]
        self._task = self._episodes = None  # type: ignore[assignment]
        for slot in self._frames:
            slot.release()
        self._frames = []

    # -- flags --------------------------------------------------------------------------------
    def word(self, index: int) -> int:
        return int(self.header[index])

    def set_word(self, index: int, value: int) -> None:
        self.header[index] = value

    @property
    def closed(self) -> bool:
        return bool(self.header[_Header.CLOSED])

    # -- names --------------------------------------------------------------------------------
    def set_task(self, task: str) -> None:
        """Publish a new scene (task name); the streamer reloads its model when it changes."""
        _write_name(self._task, task)
        self.header[_Header.SCENE] += 1

    def task(self) -> tuple[int, str]:
        """(scene serial, task name)."""
        return int(self.header[_Header.SCENE]), _read_name(self._task)

    def set_episode(self, slot: int, episode: str) -> None:
        _write_name(self._episodes[slot - 1], episode)

    def episode(self, slot: int) -> str | None:
        """The episode id in ``slot`` (1..EPISODE_SLOTS); ``None`` for slot 0."""
        if slot <= 0:
            return None
        return _read_name(self._episodes[slot - 1])

    def frame_slot(self, index: int) -> _FrameSlot:
        return self._frames[index]

    # -- joint ring ---------------------------------------------------------------------------
    def push(self, record: np.ndarray) -> None:
        """Append one ``(RECORD,)`` record (loop side; never waits)."""
        head = int(self.header[_Header.HEAD])
        self.ring[head % self.layout.capacity] = record
        self.header[_Header.HEAD] = head + 1

    def take(self, limit: int) -> np.ndarray:
        """Copy out up to ``limit`` unread records ``(n, RECORD)`` (streamer side). Records the
        loop overwrote before they were read are skipped and added to the ``lost`` count."""
        head, tail = int(self.header[_Header.HEAD]), int(self.header[_Header.TAIL])
        capacity = self.layout.capacity
        if head - tail > capacity - 1:
            # keep a one-record margin: the slot at ``head`` may be mid-write
            self.header[_Header.LOST] += head - tail - (capacity - 1)
            tail = head - (capacity - 1)
        n = min(limit, head - tail)
        index = np.arange(tail, tail + n) % capacity
        records = self.ring[index].copy()
        self.header[_Header.TAIL] = tail + n
        return records

    @property
    def lost(self) -> int:
        return int(self.header[_Header.LOST])

    # -- snapshot -----------------------------------------------------------------------------
    def write_snapshot(self, qpos: np.ndarray, time_s: float, seq: int, slot: int) -> None:
        """The model's ``qpos`` at sim time ``time_s`` for the render of frame ``seq``."""
        nq = len(qpos)
        if nq > NQ_MAX:
            raise SharedStateError(f"model has nq={nq} > {NQ_MAX}")
        self.header[_Header.SNAP_LOCK] += 1
        self.snap[0], self.snap[1], self.snap[2], self.snap[3] = time_s, seq, slot, nq
        self.snap[4 : 4 + nq] = qpos
        self.header[_Header.SNAP_LOCK] += 1

    def read_snapshot(self, after: int) -> tuple[np.ndarray, float, int, int] | None:
        """(qpos, time s, frame seq, episode slot) if a snapshot newer than ``after`` exists;
        ``None`` also while the loop holds the slot through :data:`READ_TRIES` spins (it was
        preempted mid-write: normal on a busy machine, so the caller just asks again later)."""
        for _ in range(READ_TRIES):
            lock = int(self.header[_Header.SNAP_LOCK])
            if lock == 0 or (lock % 2 == 0 and int(self.snap[1]) <= after):
                return None
            if lock % 2 == 0:
                t, seq, slot, nq = (float(v) for v in self.snap[:4])
                qpos = self.snap[4 : 4 + int(nq)].copy()
                if int(self.header[_Header.SNAP_LOCK]) == lock:
                    return qpos, t, int(seq), int(slot)
            time.sleep(0)
        return None


class _FrameSlot:
    """One camera's newest encoded frame behind a seqlock (odd counter = being written)."""

    def __init__(self, buffer, offset: int, capacity: int) -> None:
        self.words = np.ndarray((4,), np.int64, buffer, offset)
        self.time = np.ndarray((1,), np.float64, buffer, offset + 32)
        self.data = np.ndarray((capacity,), np.uint8, buffer, offset + 40)

    def release(self) -> None:
        self.words = self.time = self.data = None  # type: ignore[assignment]

    def seq(self) -> int:
        """Seq of the newest frame (-1 before the first); written last, so a frame read after
        seeing it is at least that new."""
        return int(self.words[1]) if int(self.words[0]) else -1

    def write(self, seq: int, time_s: float, payload: bytes) -> None:
        if len(payload) > len(self.data):
            raise SharedStateError(f"frame of {len(payload)} bytes > slot of {len(self.data)}")
        self.words[0] += 1
        self.data[: len(payload)] = np.frombuffer(payload, np.uint8)
        self.words[1], self.words[2], self.time[0] = seq, len(payload), time_s
        self.words[0] += 1

    def read(self, tries: int = READ_TRIES) -> tuple[int, float, bytes] | None:
        """(seq, time s, payload) of the newest frame; ``None`` before the first one, or while
        the streamer holds the slot through ``tries`` spins (preempted mid-write: read later)."""
        for _ in range(tries):
            lock = int(self.words[0])
            if lock == 0:
                return None
            if lock % 2 == 0:
                seq, n, t = int(self.words[1]), int(self.words[2]), float(self.time[0])
                payload = self.data[:n].tobytes()
                if int(self.words[0]) == lock:
                    return seq, t, payload
            time.sleep(0)
        return None


def _write_name(target: np.ndarray, name: str) -> None:
    raw = name.encode()
    if len(raw) >= NAME_BYTES:
        raise SharedStateError(f"name {name!r} is longer than {NAME_BYTES - 1} bytes")
    target[:] = 0
    target[: len(raw)] = np.frombuffer(raw, np.uint8)


def _read_name(source: np.ndarray) -> str:
    raw = source.tobytes()
    return raw[: raw.index(0)].decode() if 0 in raw else raw.decode()
