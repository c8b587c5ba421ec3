"""Trials in this process: the plan of an evaluation, and the real robot driven to outcomes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.evaluation.errors import EvaluationError
from services.evaluation.evaluate import EvalConfig, plan_trials
from services.evaluation.trials.recorder import TrialRecorder
from services.evaluation.trials.results import TrialSpec
from services.evaluation.trials.trial import TrialRunner, robot_settings


def test_plan_runs_every_condition_with_seeds_from_the_first(tmp_path: Path) -> None:
    config = EvalConfig(Path("ckpt"), "two-target", tmp_path, trials=3, seed=7, videos=1)
    specs, instructions = plan_trials(config)
    assert instructions == {"up": "put ball upward", "down": "put ball downward"}
    assert [(s.condition, s.seed) for s in specs] == [
        ("up", 7), ("up", 8), ("up", 9), ("down", 7), ("down", 8), ("down", 9)]  # fmt: skip
    assert [s.instruction for s in specs] == ["put ball upward"] * 3 + ["put ball downward"] * 3
    assert [bool(s.video) for s in specs] == [True, False, False] * 2
    assert specs[0].video == str(tmp_path / "videos" / "up-seed7.mp4")


def test_plan_swaps_the_instructions(tmp_path: Path) -> None:
    config = EvalConfig(Path("c"), "two-source", tmp_path, trials=1, instruction_swap=True)
    specs, _ = plan_trials(config)
    assert [(s.condition, s.instruction) for s in specs] == [
        ("up", "pick ball downward"), ("down", "pick ball upward")]  # fmt: skip


def test_a_tiny_policy_runs_trials_to_an_outcome_and_the_fault_is_released(
    tiny_bi_act: Path,
) -> None:
    runner = TrialRunner(tiny_bi_act, "two-target", time_limit=1.0)
    try:
        first = runner.run(TrialSpec("up", 0, "put ball upward"))
        second = runner.run(TrialSpec("down", 1, "put ball downward"))
    finally:
        runner.close()
    for result in (first, second):
        assert result.outcome in ("fault", "timeout", "dropped", "success")
        assert 0.0 < result.duration_s <= 1.0 + 1e-9
        assert len(result.final_ball_xy) == 2
    assert (second.condition, second.seed) == ("down", 1)
    data = first.to_json(with_joints=True)
    assert set(data["joints"]) == {"t", "follower", "leader"}
    assert "joints" not in first.to_json()


def test_executor_settings_reach_the_robot_and_bad_ones_are_named(tiny_bi_act: Path) -> None:
    runner = TrialRunner(tiny_bi_act, "two-target", executor={"requery_s": 0.3, "ensemble": False})
    try:
        config = runner.robot.executor.config
        assert (config.requery_s, config.ensemble) == (0.3, False)  # not the defaults
    finally:
        runner.close()
    with pytest.raises(EvaluationError, match="unknown executor settings \\['requery'\\]"):
        robot_settings("two-target", "up", {"requery": 0.3})
    with pytest.raises(EvaluationError, match="requery_s"):
        robot_settings("two-target", "up", {"requery_s": -1.0})


@pytest.mark.slow
def test_the_replayed_demonstration_succeeds_deterministically_on_video(tmp_path: Path) -> None:
    from services.controller.replay.demo import scripted_demonstration
    from services.controller.replay.policy import ReplayPolicy
    from services.recorder.dataset.video import probe_video

    policy = ReplayPolicy(scripted_demonstration("two-target", "up", 0))
    runner = TrialRunner(policy, "two-target")
    try:
        video = tmp_path / "up.mp4"
        first = runner.run(TrialSpec("up", 0, "put ball upward", str(video)))
        again = runner.run(TrialSpec("up", 0, "put ball upward"))
    finally:
        runner.close()
    assert first.outcome == "success", first
    assert list(first.phases) == ["pick", "move", "place"]
    assert first.in_target_of == ["up"] and first.first_lifted == "ball"
    assert (again.outcome, again.phases) == (first.outcome, first.phases)
    info = probe_video(video)
    assert info["codec"] == "h264" and info["frames"] >= 25 * first.duration_s - 2
    joints = np.asarray(first.joints.follower)
    assert joints.shape[1] == 5 and len(joints) == pytest.approx(20 * first.duration_s, abs=2)


def test_the_first_ball_lifted_names_the_distractor_a_policy_went_for() -> None:
    """Three-ball "up" has a distractor on the down source: the Two-Source "down"
    demonstration, replayed there, picks it (the judge, which follows ``ball``, times out)."""
    from services.controller.replay.demo import scripted_demonstration
    from services.controller.replay.policy import ReplayPolicy

    policy = ReplayPolicy(scripted_demonstration("two-source", "down", 0))
    runner = TrialRunner(policy, "three-ball")
    try:
        result = runner.run(TrialSpec("up", 0, "pick ball upward"))
    finally:
        runner.close()
    assert (result.outcome, result.first_lifted) == ("timeout", "distractor1")
    assert result.to_json()["first_lifted"] == "distractor1"


def test_the_recorder_wants_every_fourth_frame_only_for_a_video() -> None:
    recorder = TrialRecorder(video_every=4)
    recorder.begin(keep_frames=False)
    assert not any(recorder.wants_frame(seq) for seq in range(8))
    recorder.begin(keep_frames=True)
    assert [seq for seq in range(9) if recorder.wants_frame(seq)] == [0, 4, 8]
