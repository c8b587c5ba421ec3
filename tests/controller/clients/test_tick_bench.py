"""`bivla bench tick`: times real lockstep ticks of an autonomous episode fed by the stub."""

from __future__ import annotations

import argparse

import numpy as np

from services.controller.clients import tickbench


def test_the_stub_answers_with_the_follower_held() -> None:
    class Obs:
        follower = np.arange(15.0).reshape(3, 5)
        seq, time = 7, 0.25

    chunk = tickbench.ConstantChunks(rows=4, dt=0.01).request(Obs(), 1.0)
    assert chunk.actions.shape == (4, 15) and (chunk.actions == np.arange(15.0)).all()
    assert (chunk.seq, chunk.time, chunk.dt) == (7, 0.25, 0.01)


def test_time_ticks_reports_microseconds_per_tick() -> None:
    figures = tickbench.time_ticks(300, warmup=50)
    assert figures["ticks"] == 300 and figures["episodes"] == 1
    assert 0 < figures["tick_median_us"] <= figures["tick_p99_us"]
    assert figures["mj_step_median_us"] > 0


def test_registers_as_bench_tick() -> None:
    parser = argparse.ArgumentParser()
    tickbench.register(parser.add_subparsers())
    args = parser.parse_args(["tick", "--ticks", "5", "--joints-every", "1"])
    assert (args.ticks, args.joints_every, args.func) == (5, 1, tickbench.run)
