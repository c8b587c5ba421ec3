"""Loop pacing and statistics, per-tick cost, scripted teleoperation, and the CLI."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pytest

from services.controller.control.config import ControllerConfig
from services.controller.control.controller import BilateralController
from services.controller.errors import LoopError
from services.controller.runtime.looptimer import LoopTimer, _longest_run
from services.controller.teleop import cli
from services.controller.teleop.episodes import bench_loop, run_episode


def test_longest_run() -> None:
    assert _longest_run(np.array([], dtype=bool)) == 0
    assert _longest_run(np.array([0, 1, 1, 0, 1, 1, 1, 0], dtype=bool)) == 3
    assert _longest_run(np.ones(5, dtype=bool)) == 5


def test_unknown_clock_mode() -> None:
    with pytest.raises(LoopError, match="realtime or lockstep"):
        LoopTimer("sometimes")


def test_realtime_timer_paces_at_1khz() -> None:
    """300 empty ticks: never early (a tick never starts before its deadline), never runs
    ahead of wall time, and the fixed deadline grid catches up, so 300 ticks take 0.3 s.
    (Lateness figures depend on machine load; the 60 s figures are in the closing note.)"""
    timer = LoopTimer("realtime")
    timer.start()
    for _ in range(300):
        timer.wait()
        timer.done()
    stats = timer.stats()
    assert stats.ticks == 300
    assert np.all(timer._late[:300] >= 0.0)
    # tick k is due at t0 + k ms; a tick that starts on its deadline differs from it by a
    # rounding of the monotonic clock's large values (0.29899999... failed once)
    assert timer._start[299] - timer._t0 >= 0.299 - 1e-9
    assert stats.elapsed == pytest.approx(0.299, rel=0.1)
    assert stats.period_mean == pytest.approx(1e-3, rel=0.1)


def test_lockstep_timer_does_not_wait() -> None:
    timer = LoopTimer("lockstep")
    timer.start()
    t0 = time.perf_counter()
    for _ in range(1000):
        timer.wait()
        timer.done()
    assert time.perf_counter() - t0 < 0.1
    assert timer.stats().speed > 10.0


def test_timer_counts_late_ticks_and_overruns() -> None:
    """One ~4 ms overrun: the ticks due meanwhile start late (a miss run about as long as the
    overrun in ms), then the fixed grid catches up."""
    timer = LoopTimer("realtime")
    timer.start()
    stall = 0.0
    for k in range(60):
        timer.wait()
        if k == 10:
            t = time.perf_counter()
            time.sleep(0.004)
            stall = time.perf_counter() - t
        timer.done()
    stats = timer.stats()
    assert stats.overruns >= 1
    expected = stall / 1e-3  # ticks due during the stall, each later than 0.5 ms
    # Not caught up would be a run to the end (~49 ticks); a loaded machine adds a few late
    # ticks of its own (8 for a 4.1 ms stall was seen with two test runs side by side).
    assert expected - 2 <= stats.longest_miss_run <= expected + 12
    assert stats.lateness_max_us > 3000


def test_controller_tick_cost() -> None:
    """One controller step (both arms: observers, law, limits) costs well under the 1 ms
    period: best of 10 batches (robust to a busy machine) under 150 us; ~35 us on the idle
    2-core dev machine."""
    c = BilateralController(ControllerConfig(), np.zeros((2, 5)))
    c.set_mode("teleop")
    angles = np.zeros((2, 5))
    best = float("inf")
    for batch in range(10):
        t0 = time.perf_counter()
        for k in range(300):
            angles[:, 1] = 1e-4 * np.sin((batch * 300 + k) * 1e-2)
            c.step(angles)
        best = min(best, (time.perf_counter() - t0) / 300)
    assert c.mode.value == "teleop"
    assert best < 150e-6


@pytest.mark.parametrize("task", ["two-target", "two-source", "three-ball"])
@pytest.mark.parametrize("condition", ["up", "down"])
def test_scripted_teleop_succeeds(task: str, condition: str) -> None:
    """The operator only pushes the leader; the follower does the task through the loop."""
    r = run_episode(task, condition, seed=3)
    assert r.success, (r.outcome, r.phases, r.fault)
    assert all(t is not None for t in r.phases.values())
    q = r.quality
    assert np.max(q.position_max) < 5e-3  # leader and follower agree within 5 mrad
    assert q.contact_ticks > 500 and q.held_ticks > 500
    # a real squeeze (the hand closes 16 mm past contact at ~60 N/m, clipped to 1 N): the
    # follower's fingers push on the ball in the closing (-) direction ...
    assert -q.grasp_mean_follower[4] > 0.5 and q.grasp_peak_follower[4] > 0.5
    # ... that the leader feels: over the held ticks the mean reactions cancel within 0.05 N
    # (the law's tau_l + tau_f -> 0; what is left is the carry accelerations / Kf)
    assert abs(q.grasp_mean_leader[4] + q.grasp_mean_follower[4]) < 0.05


def test_scripted_teleop_with_quantised_encoders() -> None:
    """4096-count encoders (1.5 mrad steps) with the encoder cut-offs: the task still succeeds
    and tau_l + tau_f in contact stays under 0.4 N*m RMS (measured 0.1-0.25; with the default
    300 rad/s cut-offs it is 1.5-2.2 N*m)."""
    r = run_episode("two-source", "down", seed=2, encoder_counts=4096)
    assert r.success, (r.outcome, r.phases, r.fault)
    assert np.max(r.quality.force_sum_rms) < 0.4
    assert np.max(r.quality.position_max[:4]) < 8e-3  # a few encoder counts


@pytest.mark.slow
@pytest.mark.parametrize("seed", [5, 6, 7, 8])
def test_scripted_teleop_more_seeds(seed: int) -> None:
    for task in ("two-target", "three-ball"):
        r = run_episode(task, "down" if seed % 2 else "up", seed)
        assert r.success, (task, seed, r.outcome, r.phases, r.fault)


def test_bench_loop_lockstep() -> None:
    stats, fault = bench_loop(2.0, "lockstep")
    assert fault is None
    assert stats.ticks == 2000 and stats.speed > 1.5


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="bivla")
    cli.register(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_teleop_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = _parse(["teleop", "--task", "two-source", "--condition", "up", "--seeds", "1", "--json"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    (pair,) = doc["pairs"]
    assert (pair["task"], pair["condition"], pair["episodes"]) == ("two-source", "up", 1)
    assert pair["success_rate"] == 1.0
    assert set(pair["position_error_rms"]) == {"joint1", "joint2", "joint3", "joint4", "gripper"}


def test_fifo_priority_out_of_range() -> None:
    from services.controller.runtime.looptimer import set_fifo_priority

    with pytest.raises(LoopError, match=r"1\.\.99"):
        set_fifo_priority(0)


def test_cli_rejects_unknown_task() -> None:
    from bivla.errors import ConfigError

    args = _parse(["teleop", "--task", "juggle"])
    with pytest.raises(ConfigError, match="unknown task 'juggle'"):
        args.func(args)
