"""The robot service in ``realtime`` over a real loopback network: the loop process publishes
through its streamer process (joints via the shared ring, frames rendered there)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
from test_robot_service import Watch, _env, start, stop, wait_for_token

from bivla.bus import BusSettings, open_session

pytestmark = [pytest.mark.network, pytest.mark.slow]


def streamers(pid: int) -> list[int]:
    """Child processes of ``pid`` running the streamer (the other child is multiprocessing's
    resource tracker, which unlinks the shared block should the robot crash)."""
    path = Path(f"/proc/{pid}/task/{pid}/children")
    kids = [int(p) for p in path.read_text().split()] if path.exists() else []
    return [k for k in kids if b"services.controller.streaming.main" in _cmdline(k)]


def python_blocks() -> set[str]:
    """Names of ``multiprocessing.shared_memory`` blocks (zenoh keeps files of its own there)."""
    return {name for name in os.listdir("/dev/shm") if name.startswith("psm_")}


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def test_realtime_robot_streams_every_sample_and_frames_then_exits_clean(router_endpoint) -> None:
    shm_before = python_blocks()
    robot = start(["robot", "--clock", "realtime"], _env(router_endpoint))
    try:
        with open_session(BusSettings(connect=[router_endpoint])) as session:
            wait_for_token(session, "robot")
            streamer = streamers(robot.pid)
            assert len(streamer) == 1, "the realtime robot runs one streamer process"
            watch = Watch(session)
            time.sleep(3.0)
            watch.close()
    finally:
        took = stop(robot)
    assert robot.returncode == 0, robot.stderr.read()
    assert took < 2.0, f"robot took {took:.2f} s to exit after SIGINT"
    seq = np.array([s.seq for s in watch.samples])
    assert len(seq) > 2500, f"{len(seq)} joint samples in 3 s of a 1 kHz robot"
    assert np.array_equal(np.diff(np.sort(seq)), np.ones(len(seq) - 1)), "seq gaps"
    assert watch.joint_stats.dropped == 0
    for camera, frames in watch.frames.items():
        # Frames are taken every 10 ms of sim time; a render that falls behind is skipped, not
        # queued (the rate is a figure of `bivla bench robot`: a loaded 2-core CI machine drew
        # 35 Hz here). What must hold: frames flow, in order, on the 100 Hz grid of sim time.
        assert len(frames) > 30, f"{len(frames)} {camera} frames in 3 s"
        assert frames[0].width == 224 and frames[0].height == 126
        times = np.array([f.time for f in frames])
        assert np.all(np.diff(times) > 0), f"{camera} frames out of order"
        assert np.allclose(times * 100, np.round(times * 100), atol=1e-6), f"{camera} off grid"
        assert np.all(np.diff([f.seq for f in frames]) >= 1)
    assert not Path(f"/proc/{streamer[0]}").exists(), "the streamer outlived the robot"
    assert python_blocks() <= shm_before, "the shared block was not unlinked"


def test_the_robot_stops_with_a_reason_when_its_streamer_dies(router_endpoint) -> None:
    import signal

    shm_before = python_blocks()
    robot = start(["robot", "--clock", "realtime"], _env(router_endpoint))
    try:
        with open_session(BusSettings(connect=[router_endpoint])) as session:
            wait_for_token(session, "robot")
        (streamer,) = streamers(robot.pid)
        os.kill(streamer, signal.SIGKILL)
        robot.wait(5.0)
    finally:
        stop(robot)
    assert robot.returncode != 0
    assert "streamer process exited with code -9" in robot.stderr.read()
    assert python_blocks() <= shm_before


def test_sigterm_to_the_whole_group_stops_robot_and_streamer_cleanly(router_endpoint) -> None:
    """`docker stop` and process managers signal the group: the streamer must outlast the
    robot's loop, so the robot exits 0 without seeing its streamer gone."""
    import signal
    import subprocess
    import sys

    robot = subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", "robot", "--clock", "realtime"],
        env=_env(router_endpoint), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        with open_session(BusSettings(connect=[router_endpoint])) as session:
            wait_for_token(session, "robot")
        (streamer,) = streamers(robot.pid)
        begin = time.monotonic()
        os.killpg(robot.pid, signal.SIGTERM)
        robot.wait(5.0)
        took = time.monotonic() - begin
    finally:
        stop(robot)
    stderr = robot.stderr.read()
    assert robot.returncode == 0, stderr
    assert "streamer process exited" not in stderr
    assert took < 2.0, f"{took:.2f} s to exit"
    time.sleep(0.5)
    assert not Path(f"/proc/{streamer}").exists()
