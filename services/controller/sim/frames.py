"""Camera frames of the robot: rendered every camera period of sim time, encoded, published.

In ``lockstep`` rendering happens on the loop thread (deterministic). A source may be told which
frames to draw at once (``eager``, default all); the others only take their view of the scene
(a tenth of a render's cost) and are drawn if :meth:`FrameSource.latest` asks for them before
the next frame, e.g. for an observation: an evaluation without video draws one frame in ten,
the same pixels as drawing all of them. In
``realtime`` the loop thread only copies the joint positions (a few microseconds) and a render
thread draws and encodes them, so rendering never makes a 1 kHz tick late; if the render thread
falls behind, the oldest pending snapshot is replaced (counted in ``skipped``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from bivla.keys import CAMERAS
from bivla.messages import Frame, FrameEncoding

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameSettings:
    """width, height: px; encoding: jpeg or raw; quality: JPEG quality 1..100."""

    width: int
    height: int
    encoding: FrameEncoding
    quality: int = 90


def encode_frame(
    image: np.ndarray, camera: str, time: float, seq: int, episode: str | None, s: FrameSettings
) -> Frame:
    """Wrap an ``(H, W, 3)`` uint8 RGB image into a :class:`Frame` (JPEG-encoded or raw)."""
    height, width = image.shape[:2]
    if s.encoding is FrameEncoding.JPEG:
        ok, buffer = cv2.imencode(
            ".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, s.quality]
        )
        if not ok:
            raise RuntimeError(f"JPEG encoding of a {width}x{height} {camera} image failed")
        data = buffer.tobytes()
    else:
        data = np.ascontiguousarray(image).tobytes()
    return Frame(
        time=time,
        seq=seq,
        camera=camera,
        encoding=s.encoding,
        width=width,
        height=height,
        data=data,
        episode=episode,
    )


@dataclass
class Snapshot:
    """What a render needs: joint positions of the whole model at a sim time."""

    qpos: np.ndarray
    time: float
    seq: int
    episode: str | None


class FrameSource:
    """Produces both cameras' frames for one workcell and hands them to ``publish``.

    Args:
        workcell: the simulator workcell (``model``, ``data``).
        settings: size and encoding.
        publish: called with each new :class:`Frame` (from the loop or the render thread).
        asynchronous: render on a thread of its own (realtime) instead of the caller's.
        eager: (not asynchronous) which frames, by seq, to draw and publish at once; the others
            are drawn (and published) only when :meth:`latest` wants them. ``None``: all.
    """

    def __init__(
        self,
        workcell,
        settings: FrameSettings,
        publish: Callable[[Frame], None],
        asynchronous: bool,
        eager: Callable[[int], bool] | None = None,
    ) -> None:
        self.settings = settings
        self._eager = eager
        self._deferred: Snapshot | None = None
        self.skipped = 0
        self.rendered = 0
        self._workcell = workcell
        self._publish = publish
        self._latest: dict[str, Frame] = {}
        self._lock = threading.Condition()
        self._pending: Snapshot | None = None
        self._closed = False
        self._seq = self._first = 0
        self._thread: threading.Thread | None = None
        self._cameras = None
        if asynchronous:
            self._thread = threading.Thread(target=self._render_loop, name="render", daemon=True)
            self._thread.start()
        else:
            self._cameras = self._open_cameras(workcell.data)

    def _open_cameras(self, data):
        from services.simulator.cameras import Cameras

        view = _View(self._workcell.model, data)
        return Cameras(view, size=(self.settings.height, self.settings.width))

    def capture(self, episode: str | None) -> None:
        """Take the frames of the present sim state (call once per camera period)."""
        snap = Snapshot(self._workcell.data.qpos.copy(), self._workcell.time, self._seq, episode)
        self._seq += 1
        if self._thread is None:
            if self._eager is None or self._eager(snap.seq):
                self._deferred = None
                self._render(self._cameras, snap)
            else:
                self._take_views(self._cameras, snap)
                self._deferred = snap
            return
        with self._lock:
            if self._pending is not None:
                self.skipped += 1
            self._pending = snap
            self._lock.notify()

    def latest(self) -> dict[str, Frame]:
        """The newest frame of each camera since the last :meth:`forget` (empty before); a
        frame taken but not drawn yet is drawn (and published) now."""
        deferred, self._deferred = self._deferred, None
        if deferred is not None:
            self._draw(self._cameras, deferred)
        with self._lock:
            return {k: f for k, f in self._latest.items() if f.seq >= self._first}

    def available(self) -> int:
        """How many cameras :meth:`latest` would give now (draws nothing)."""
        if self._deferred is not None:
            return len(CAMERAS)
        with self._lock:
            return sum(f.seq >= self._first for f in self._latest.values())

    def forget(self) -> None:
        """The scene was reset: frames taken before now no longer show it."""
        self._deferred = None
        with self._lock:
            self._first = self._seq

    def wait_for(self, seq: int, timeout: float) -> bool:
        """Block until the frames of snapshot ``seq`` (or newer) exist (async mode)."""
        with self._lock:
            return self._lock.wait_for(
                lambda: any(f.seq >= seq for f in self._latest.values()), timeout
            )

    def _render(self, cameras, snap: Snapshot) -> None:
        self._take_views(cameras, snap)
        self._draw(cameras, snap)

    def _take_views(self, cameras, snap: Snapshot) -> None:
        import mujoco

        data = cameras.workcell.data
        if data is not self._workcell.data:
            data.qpos[:] = snap.qpos
            mujoco.mj_forward(self._workcell.model, data)
        for name in CAMERAS:
            cameras.update(name)

    def _draw(self, cameras, snap: Snapshot) -> None:
        frames = {
            name: encode_frame(
                cameras.draw(name), name, snap.time, snap.seq, snap.episode, self.settings
            )
            for name in CAMERAS
        }
        with self._lock:
            self._latest.update(frames)
            self.rendered += 1
            self._lock.notify_all()
        for frame in frames.values():
            self._publish(frame)

    def _render_loop(self) -> None:
        import mujoco

        # The GL context must be created on the thread that renders with it.
        cameras = self._open_cameras(mujoco.MjData(self._workcell.model))
        try:
            while True:
                with self._lock:
                    self._lock.wait_for(lambda: self._pending is not None or self._closed)
                    if self._closed:
                        return
                    snap, self._pending = self._pending, None
                self._render(cameras, snap)
        finally:
            cameras.close()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        if self._thread is not None:
            self._thread.join(2.0)
        elif self._cameras is not None:
            self._cameras.close()


@dataclass
class _View:
    """The two attributes :class:`~services.simulator.cameras.Cameras` reads of a workcell."""

    model: object
    data: object
