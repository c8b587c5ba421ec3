"""`bivla run`'s report: per-phase rates and the robot's per-episode chunk figures."""

from __future__ import annotations

from bivla.robot_client import EpisodeResult
from services.controller.clients.run import _report, chunk_summary, progress_line, summary


def result(outcome: str, phases: dict[str, float], reason: str = "", **detail) -> EpisodeResult:
    return EpisodeResult("e", outcome=outcome, phases=phases, detail=detail, reason=reason)


def test_rates_and_chunk_figures_over_episodes() -> None:
    results = [
        result("success", {"pick": 1, "move": 2, "place": 3}, chunks=40,
               chunk_rtt_median_ms=50.0, chunk_rtt_p99_ms=90.0, watchdog_holds=0),
        result("dropped", {"pick": 1}, chunks=30, chunk_rtt_median_ms=70.0,
               chunk_rtt_p99_ms=400.0, watchdog_holds=2),
        result("fault", {}, chunks=0, watchdog_holds=1),  # no chunk arrived: no round trip
    ]  # fmt: skip
    assert summary(results) == {"pick": 2 / 3, "move": 1 / 3, "place": 1 / 3, "overall": 1 / 3}
    assert chunk_summary(results) == {
        "chunks": 70,
        "rtt_median_of_medians_ms": 60.0,
        "rtt_worst_p99_ms": 400.0,
        "watchdog_holds": 3,
    }


def test_the_report_says_where_each_ball_ended(capsys) -> None:
    import argparse
    import json

    results = [
        result("success", {"pick": 1, "move": 2, "place": 3}, ball_x=0.2, ball_y=0.1,
               ball_in="up", first_lifted="ball"),
        result("dropped", {"pick": 1}, ball_x=0.1, ball_y=0.0, ball_in="",
               first_lifted="distractor1"),
        result("success", {"pick": 1, "move": 2, "place": 3}, ball_x=0.2, ball_y=0.1,
               ball_in="up", first_lifted="ball"),
        result("timeout", {}),  # a robot that does not report the ball
    ]  # fmt: skip
    for seed, r in enumerate(results):
        r.seed = seed
    args = argparse.Namespace(task="two-target", condition="up", clock="lockstep",
                              policy=None, json=True)  # fmt: skip
    _report(args, results)
    report = json.loads(capsys.readouterr().out)
    assert report["ball_in"] == {"none": 1, "unknown": 1, "up": 2}
    assert report["episodes"][0]["final_ball_xy"] == [0.2, 0.1]
    assert report["episodes"][1]["ball_in"] == []
    assert "ball_in" not in report["episodes"][3]
    assert report["first_lifted"] == {"ball": 2, "distractor1": 1, "unknown": 1}
    assert report["episodes"][1]["first_lifted"] == "distractor1"
    args.json = False
    _report(args, results)
    printed = capsys.readouterr().out
    assert "ball ended in: none 1, unknown 1, up 2" in printed
    assert "first ball lifted: ball 2, distractor1 1, unknown 1" in printed


def test_a_fault_says_why_in_the_progress_line_and_the_report(capsys) -> None:
    import argparse
    import json

    fault = result("fault", {}, reason="gripper speed 0.31 m/s > 0.2", ball_x=0.2, ball_y=0.0,
                   ball_in="", first_lifted="")  # fmt: skip
    fault.seed = 111
    done = result("success", {"pick": 1, "move": 2, "place": 3}, ball_x=0.1, ball_y=0.1,
                  ball_in="up")  # fmt: skip
    done.seed = 112
    assert progress_line(fault) == (
        "fault (gripper speed 0.31 m/s > 0.2) phases [], ball in no target"
    )
    assert progress_line(done) == "success phases ['move', 'pick', 'place'], ball in up"
    args = argparse.Namespace(task="two-target", condition="up", clock="realtime",
                              policy=None, json=True)  # fmt: skip
    _report(args, [fault, done])
    episodes = json.loads(capsys.readouterr().out)["episodes"]
    assert [e["reason"] for e in episodes] == ["gripper speed 0.31 m/s > 0.2", ""]
    assert episodes[0]["first_lifted"] is None  # reported: no ball lifted
