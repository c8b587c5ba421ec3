"""Entry point of the robot's streamer process (started by the robot in ``realtime``):
shared block -> session -> publishers -> poll until the robot closes the block or dies.

Run by :class:`services.controller.streaming.loop_side.StreamerProcess`, not by hand:
``python -m services.controller.streaming.main --shm NAME --robot omx0 ...``.
"""

from __future__ import annotations

import argparse
import ctypes
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from multiprocessing import resource_tracker, shared_memory

import zenoh

from bivla import keys
from bivla.bus import BusSettings, open_session
from bivla.codec import encode
from bivla.keys import CAMERAS
from bivla.messages import FrameEncoding
from bivla.settings import load_settings
from services.controller.sim.frames import FrameSettings
from services.controller.streaming.shared_state import Layout, SharedState, _Header
from services.controller.streaming.streamer import MujocoSceneRenderer, Streamer, run_pumps
from services.simulator import gl

log = logging.getLogger("bivla.robot.streamer")
_PR_SET_PDEATHSIG = 1


TERM_GRACE_S = 1.0
"""After SIGTERM, how long the streamer goes on waiting for the robot to close the block."""


def _stop_event() -> threading.Event:
    """Set on SIGTERM (or when the robot dies, through the parent-death signal). SIGINT
    (Ctrl-C reaches the whole process group) is ignored: the robot closes the block once its
    loop has stopped, so its last samples are still published."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    return stop


def _until(state: SharedState, stop: threading.Event, parent: int) -> Callable[[], bool]:
    """When the streamer is done: the robot closed the block or died, or a SIGTERM is
    :data:`TERM_GRACE_S` old (a SIGTERM to the whole group reaches the robot too, and the robot
    must not see its streamer gone before its own loop has stopped)."""
    since: list[float] = []

    def done() -> bool:
        if state.closed or os.getppid() != parent:
            return True
        if stop.is_set():
            since[:] = since or [time.monotonic()]
            return time.monotonic() - since[0] > TERM_GRACE_S
        return False

    return done


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m services.controller.streaming.main")
    p.add_argument("--shm", required=True)
    p.add_argument("--robot", required=True)
    p.add_argument("--width", type=int, required=True)
    p.add_argument("--height", type=int, required=True)
    p.add_argument("--encoding", choices=[e.value for e in FrameEncoding], required=True)
    p.add_argument("--quality", type=int, default=90)
    p.add_argument("--capacity", type=int, required=True)
    p.add_argument("--frame-bytes", type=int, required=True)
    p.add_argument("--avoid-cpu", type=int, help="stay off this CPU (the robot loop's)")
    return p.parse_args(argv)


def _attach(args: argparse.Namespace) -> tuple[shared_memory.SharedMemory, SharedState]:
    shm = shared_memory.SharedMemory(name=args.shm)
    # The robot owns (and unlinks) the block; this process must not.
    resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
    layout = Layout(args.capacity, args.frame_bytes, len(CAMERAS))
    return shm, SharedState(shm.buf, layout, create=False)


def _serve(session: zenoh.Session, state: SharedState, args: argparse.Namespace, done) -> None:
    """Publishers, then joints on one thread and renders on this one (it owns the GL context)
    until ``done()``."""
    block = zenoh.CongestionControl.BLOCK
    joints = session.declare_publisher(
        keys.joints(args.robot), congestion_control=block, express=True
    )
    cameras = {name: session.declare_publisher(keys.camera(name, args.robot),
                                               congestion_control=block)
               for name in CAMERAS}  # fmt: skip
    settings = FrameSettings(args.width, args.height, FrameEncoding(args.encoding), args.quality)
    streamer = Streamer(
        state, settings,
        lambda s: joints.put(encode(s)),
        lambda f: cameras[f.camera].put(encode(f)),
        lambda task: MujocoSceneRenderer(task, args.height, args.width),
    )  # fmt: skip
    state.set_word(_Header.READY, 1)
    try:
        run_pumps(streamer.render_new, streamer.publish_joints, done)
    finally:
        streamer.publish_joints()  # what the loop wrote before closing
        streamer.close()


def main(argv: Sequence[str] | None = None) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    args = _parse(argv)
    logging.basicConfig(level="INFO", format="%(asctime)s %(name)s %(levelname)s %(message)s")
    shm, state = _attach(args)
    done = _until(state, _stop_event(), os.getppid())
    others = os.sched_getaffinity(0) - {args.avoid_cpu}
    if args.avoid_cpu is not None and others:
        os.sched_setaffinity(0, others)
    try:
        with open_session(load_settings(BusSettings)) as session:
            _serve(session, state, args, done)
    finally:
        state.release()
        shm.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
