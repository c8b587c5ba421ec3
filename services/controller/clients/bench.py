"""``bivla bench robot``: the robot service in realtime under load, measured from outside.

Starts an embedded router, a replay policy and the robot (``realtime``) as separate processes,
subscribes to everything the robot publishes from this process, runs autonomous episodes
back to back for ``--seconds``, then stops the robot and prints one JSON document: tick lateness
(median, p99, share later than 0.5 ms, longest miss run), samples lost at the subscriber,
end-to-end latency of a joint sample (tick -> subscriber callback) and the chunk query round
trip with the replay policy (median, p99). To tell the causes of late ticks apart it also
reports the loop thread's page faults and context switches (``loop_thread``) and the share of
each CPU's time the hypervisor took during the episodes (``cpu_steal_share``; see
:mod:`services.controller.runtime.oscounters`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from services.simulator import gl


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "robot",
        help="robot service: loop timing, streaming, chunk RTT",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="measured run time, s")
    parser.add_argument("--port", type=int, default=27700, help="loopback port of the router")
    parser.add_argument("--json", action="store_true", help="print JSON only (no progress)")
    parser.add_argument(
        "--loop-cpu",
        type=int,
        help="pin the robot's 1 kHz loop to this CPU (BIVLA_ROBOT_LOOP_CPU) and keep this "
        "process, its router and the policy off it; default: no pinning",
    )
    parser.set_defaults(func=run)


def _spawn(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bivla.cli.main", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _interrupt(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()


class _Tap:
    """Records (seq, tick wall time, receive time) of joint samples and frame counts."""

    def __init__(self) -> None:
        self.seq: list[int] = []
        self.latency: list[float] = []
        self.frames = 0
        self.events: list[Any] = []

    def joint(self, received) -> None:
        self.seq.append(received.message.seq)
        self.latency.append(received.received_at - received.message.wall_time)

    def frame(self, received) -> None:
        self.frames += 1


DEMO_SEED = 0
"""The Two-Target Up scene the replay policy's demonstration is recorded on; every benchmark
episode resets to it, so each one replays the demonstration in its own scene."""


def run_episodes(robot, seconds: float, say) -> dict[str, int]:
    """Reset ``robot`` (a :class:`~bivla.robot_client.RobotClient`) to the demo's scene and run
    an autonomous episode, again and again, for ``seconds``; outcome counts."""
    from bivla.messages import ControlAction, RobotMode
    from bivla.robot_client import RobotRefused

    outcomes: dict[str, int] = {}
    end = time.monotonic() + seconds
    number = 0
    while time.monotonic() < end:
        number += 1
        try:
            robot.reset("two-target", "up", DEMO_SEED)
            episode = robot.start(RobotMode.AUTONOMOUS)
        except RobotRefused as exc:
            say(f"episode {number}: refused ({exc}); clearing any fault")
            with contextlib.suppress(RobotRefused):
                robot.control(ControlAction.CLEAR_FAULT)
            outcomes["refused"] = outcomes.get("refused", 0) + 1
            continue
        result = robot.wait(episode, max(1.0, end - time.monotonic()))
        key = result.outcome or "unfinished"
        outcomes[key] = outcomes.get(key, 0) + 1
        say(f"episode {number}: {key}")
    return outcomes


def _measure(args: argparse.Namespace, env: dict[str, str], tmp: Path, tap: _Tap, say):
    """Replay policy + realtime robot as processes; episodes while ``tap`` listens."""
    from bivla import keys
    from bivla.bus import BusSettings, Subscription, open_session
    from bivla.messages import Frame, JointSample
    from bivla.robot_client import RobotClient
    from services.controller.runtime.oscounters import read_cpu_times, steal_shares

    policy = _spawn(["replay-policy", str(tmp / "demo.npz")], env)
    robot = _spawn(["robot", "--clock", "realtime", "--stats-out", str(tmp / "robot.json")], env)
    try:
        with open_session(BusSettings(connect=[env["BIVLA_ZENOH_CONNECT"]])) as session:
            _wait_tokens(session, ("robot", "policy"))
            with (
                Subscription(session, keys.joints(), tap.joint, JointSample),
                Subscription(session, "bivla/omx0/camera/*", tap.frame, Frame),
            ):
                say(f"running autonomous episodes for {args.seconds:g} s ...")
                cpu_before = read_cpu_times()
                with RobotClient(session) as client:
                    outcomes = run_episodes(client, args.seconds, say)
                cpu_after = read_cpu_times()
                time.sleep(0.5)
    finally:
        _interrupt(robot)
        _interrupt(policy)
    steal = steal_shares(cpu_before, cpu_after) if cpu_before and cpu_after else None
    return outcomes, steal


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from bivla.bus import embedded_router
    from services.controller.replay.demo import scripted_demonstration
    from services.controller.runtime.runstats import percentiles

    def say(text: str) -> None:
        if not args.json:
            print(text, file=sys.stderr, flush=True)

    endpoint = f"tcp/127.0.0.1:{args.port}"
    env = {**os.environ, "BIVLA_ZENOH_CONNECT": endpoint, "BIVLA_ZENOH_MODE": "client"}
    if args.loop_cpu is not None:
        _keep_off(args.loop_cpu)
        env["BIVLA_ROBOT_LOOP_CPU"] = str(args.loop_cpu)
    tmp = Path(tempfile.mkdtemp(prefix="bivla-bench-"))
    say("recording a scripted demonstration for the replay policy ...")
    scripted_demonstration("two-target", "up", DEMO_SEED).save(tmp / "demo.npz")
    tap = _Tap()
    with embedded_router([endpoint]):
        outcomes, steal = _measure(args, env, tmp, tap, say)
    stats = json.loads((tmp / "robot.json").read_text())
    seq = np.asarray(tap.seq)
    lost = int(np.clip(np.diff(np.sort(seq)) - 1, 0, None).sum()) if seq.size > 1 else None
    result = {
        "seconds": args.seconds,
        "loop": {
            k: stats["loop"][k]
            for k in (
                "ticks",
                "lateness_median_us",
                "lateness_p99_us",
                "late_share",
                "longest_miss_run",
                "overruns",
                "resyncs",
                "work_mean_us",
                "work_p99_us",
            )
        },
        "subscriber": {
            "samples": int(seq.size),
            "lost": lost,
            "frames": tap.frames,
            "latency_ms": {
                k: (None if v is None else (v * 1e3 if k != "count" else v))
                for k, v in percentiles(tap.latency).items()
            },
        },
        "loop_thread": stats["loop_thread"],
        "cpu_steal_share": steal,
        "outbox_dropped": stats["outbox_dropped"],
        "chunk_round_trip_ms": stats["chunk_round_trip_ms"],
        "watchdog_holds": stats["watchdog_holds"],
        "episodes": outcomes,
        "loop_cpu": args.loop_cpu,
        "targets": {
            "lateness_p99_us": 100,
            "late_share": 0.005,
            "longest_miss_run": "< 20",
            "lost": 0,
        },
    }
    print(json.dumps(result, indent=2))
    return 0


def _keep_off(cpu: int) -> None:
    """Keep this process (and so the router in it and every child it starts) off ``cpu``."""
    others = os.sched_getaffinity(0) - {cpu}
    if cpu not in os.sched_getaffinity(0) or not others:
        raise SystemExit(f"bivla bench robot: --loop-cpu {cpu} needs CPU {cpu} and another one")
    os.sched_setaffinity(0, others)


def _wait_tokens(session, services: tuple[str, ...], timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    missing = set(services)
    while missing and time.monotonic() < deadline:
        for reply in session.liveliness().get("bivla/alive/**", timeout=1.0):
            if reply.ok is not None:
                missing.discard(str(reply.ok.key_expr).split("/")[2])
        time.sleep(0.2)
    if missing:
        raise TimeoutError(f"services not up after {timeout:g} s: {sorted(missing)}")
