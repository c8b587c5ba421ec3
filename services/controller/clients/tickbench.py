"""``bivla bench tick``: the cost of one lockstep tick of the robot, without inference.

Runs the real :class:`~services.controller.robot.robot.Robot` in ``lockstep`` (in this process,
no Zenoh) through autonomous episodes of ``two-target``/``up``, answered by a stub policy link
that returns at once a constant chunk (the follower's state of the observation, held). Frames
are drawn only for the observations, as in an evaluation without video. Each
``Robot.tick`` is timed with ``perf_counter_ns``; the JSON gives the median (the plain tick:
controller, episode, executor, physics), mean and tail (these include the camera captures every
10 ticks and an observation's render every 100), in microseconds, and one physics step alone
(``mj_step`` of the last scene, after the timed ticks) for comparison.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from services.simulator import gl

EPISODE_S = 8.0
"""Sim seconds per benchmark episode (the stub holds; an episode ends by the time limit)."""


class ConstantChunks:
    """A :class:`~services.controller.robot.ports.PolicyLink` that answers every observation at
    once with ``rows`` copies of the follower's state in it, ``dt`` apart."""

    def __init__(self, rows: int = 50, dt: float = 0.01) -> None:
        self.rows, self.dt = rows, dt

    def request(self, observation: Any, timeout: float) -> Any:
        from bivla.messages import ActionChunk

        row = np.asarray(observation.follower, dtype=np.float64).reshape(1, -1)
        return ActionChunk(
            seq=observation.seq,
            time=observation.time,
            dt=self.dt,
            actions=np.repeat(row, self.rows, axis=0),
            model_id="constant",
        )

    def submit(self, observation: Any, done: Any) -> None:
        done(self.request(observation, 0.0), None)


class _Discard:
    """Outputs that keep nothing."""

    def joints(self, sample: Any) -> None:
        pass

    def frame(self, frame: Any) -> None:
        pass

    def event(self, event: Any) -> None:
        pass


def _start_episode(robot: Any, seed: int) -> None:
    from bivla.messages import ControlAction, ControlRequest, RobotMode

    robot.execute(
        ControlAction.RESET,
        ControlRequest(task="two-target", condition="up", seed=seed, time_limit=EPISODE_S),
    )
    robot.execute(ControlAction.START, ControlRequest(mode=RobotMode.AUTONOMOUS))


def time_ticks(ticks: int, joints_every: int = 50, warmup: int = 500) -> dict[str, float | int]:
    """Time ``ticks`` lockstep ticks (after ``warmup`` untimed ones) of autonomous episodes
    with :class:`ConstantChunks`, a joint sample given out every ``joints_every`` ticks (50:
    what an evaluation keeps); figures in microseconds per tick."""
    from services.controller.robot.robot import Robot
    from services.controller.robot.settings import RobotSettings

    settings = RobotSettings(clock="lockstep", task="two-target", condition="up", seed=0)
    robot = Robot(
        settings, _Discard(), ConstantChunks(), frames_wanted=lambda: False,
        joints_every=joints_every,
    )  # fmt: skip
    spent = np.empty(ticks, dtype=np.int64)
    try:
        seed, done = 0, -warmup
        while done < ticks:
            _start_episode(robot, seed)
            seed += 1
            while robot.episode is not None and done < ticks:
                begin = time.perf_counter_ns()
                robot.tick()
                if done >= 0:
                    spent[done] = time.perf_counter_ns() - begin
                done += 1
        step_us = _mj_step_us(robot.scene.workcell, 1000)
    finally:
        robot.close()
    us = spent / 1e3
    return {
        "ticks": ticks,
        "episodes": seed,
        "tick_median_us": round(float(np.median(us)), 2),
        "tick_mean_us": round(float(us.mean()), 2),
        "tick_p90_us": round(float(np.percentile(us, 90)), 2),
        "tick_p99_us": round(float(np.percentile(us, 99)), 2),
        "mj_step_median_us": step_us,
    }


def _mj_step_us(workcell: Any, steps: int) -> float:
    """Median of ``steps`` single physics steps of the workcell as the last tick left it, us."""
    spent = np.empty(steps)
    for i in range(steps):
        begin = time.perf_counter_ns()
        workcell.step()
        spent[i] = time.perf_counter_ns() - begin
    return round(float(np.median(spent)) / 1e3, 2)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "tick",
        help="robot: microseconds per lockstep tick, without inference",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--ticks", type=int, default=20_000, help="timed ticks")
    parser.add_argument(
        "--joints-every",
        type=int,
        default=50,
        help="give out one joint sample in this many ticks (50: an evaluation; 1: the service)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON only (the default)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    print(json.dumps(time_ticks(max(1, args.ticks), max(1, args.joints_every)), indent=2))
    return 0
