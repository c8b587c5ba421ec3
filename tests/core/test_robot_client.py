"""An episode's result as folded from the robot's events (no network: the events by hand)."""

from __future__ import annotations

from bivla.messages import Event
from bivla.robot_client import EpisodeResult


def event(kind: str, time: float, **fields) -> Event:
    return Event(time=time, wall_time=0.0, robot="omx0", kind=kind, episode="e1", **fields)


def test_phases_are_timed_from_the_start_and_the_end_keeps_outcome_reason_and_facts() -> None:
    result = EpisodeResult("e1")
    for e in (
        event("episode_started", 10.0),
        event("phase", 12.5, phase="pick"),
        event("watchdog", 13.0, reason="no chunk for 0.4 s"),
        event("episode_ended", 14.2, outcome="fault", reason="joint 2 velocity limit",
              detail={"duration": 4.2, "chunks": 30}),
    ):  # fmt: skip
        result.apply(e)
    assert result.phases == {"pick": 2.5}
    assert result.watchdog == ["no chunk for 0.4 s"]
    assert (result.outcome, result.reason, result.duration) == (
        "fault",
        "joint 2 velocity limit",
        4.2,
    )
    assert result.detail == {"duration": 4.2, "chunks": 30}


def test_a_judged_outcome_has_no_reason() -> None:
    result = EpisodeResult("e1")
    result.apply(event("episode_ended", 3.0, outcome="success", detail={"duration": 3.0}))
    assert (result.outcome, result.reason) == ("success", "")
