"""`bivla probe`: the closed-loop language probe (pure logic, then one real lockstep trial)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from bivla.cli.main import main
from bivla.messages import ActionChunk, Frame, Observation
from bivla.messages.robot import FrameEncoding
from services.evaluation.errors import EvaluationError
from services.evaluation.probe import (
    ProbingPolicy,
    alternative_embeddings,
    gap_summary,
    probe_report,
)
from services.evaluation.trials.instructions import embed

UP, DOWN = "put ball upward", "put ball downward"


class _ByEmbedding:
    """A policy whose chunk (k=4) is the first embedding value on every angle and row, plus
    the query time: what the instruction and the moment change is known exactly."""

    encoder = "fake"

    def __init__(self) -> None:
        self.seen: list[str] = []

    def predict(self, obs: Observation) -> ActionChunk:
        self.seen.append(obs.instruction)
        actions = np.full((4, 15), float(obs.embedding[0]) + obs.time)
        return ActionChunk(seq=obs.seq, time=obs.time, dt=0.01, actions=actions, model_id="m")


def _embedding(first: float) -> np.ndarray:
    return np.array([first, 0.0, 0.0], dtype=np.float32)


def observation(embedding: np.ndarray, encoder: str) -> Observation:
    """Instruction UP at t = 1.25 s (the probe never looks at the frames)."""
    frame = Frame(time=0.0, seq=1, camera="overhead", encoding=FrameEncoding.RAW, width=2,
                  height=2, data=bytes(12))  # fmt: skip
    follower = np.linspace(-1, 1, 15).reshape(3, 5)
    return Observation(robot="omx0", episode="e1", seq=7, time=1.25, follower=follower,
                       overhead=frame, gripper=frame, instruction=UP, embedding=embedding,
                       encoder=encoder)  # fmt: skip


def test_the_robot_gets_the_driving_chunk_and_every_alternative_is_recorded() -> None:
    policy = _ByEmbedding()
    probing = ProbingPolicy(policy, {DOWN: _embedding(0.5)})
    obs = observation(embedding=_embedding(0.1), encoder="fake")  # instruction UP, time 1.25
    chunk = probing.predict(obs)
    assert chunk.actions[0, 0] == pytest.approx(1.35)  # the driving instruction's chunk
    assert policy.seen == [UP, DOWN]
    (query,) = probing.queries
    assert query.time == 1.25 and query.follower.shape == (5,)
    assert list(query.chunks) == [UP, DOWN] and query.chunks[DOWN].shape == (4, 5)
    np.testing.assert_allclose(query.gap(UP, DOWN), np.full(5, 0.4), rtol=1e-6)


def test_gaps_are_median_and_max_over_queries() -> None:
    probing = ProbingPolicy(_ByEmbedding(), {DOWN: _embedding(0.0)})
    for first in (0.1, 0.2, 0.6):  # gaps 0.1, 0.2, 0.6 on every joint
        probing.predict(observation(embedding=_embedding(first), encoder="fake"))
    gaps = gap_summary(probing.queries, UP)[DOWN]
    assert gaps["median"] == pytest.approx([0.2] * 5) and gaps["max"] == pytest.approx([0.6] * 5)
    report = probe_report(probing.queries, UP)
    assert len(report["queries"]) == 3 and report["joints"][0] == "joint1"
    assert set(report["queries"][0]["chunk_end"]) == {UP, DOWN}
    assert gap_summary([], UP) == {}


def test_alternatives_leave_out_the_driving_text_and_repeats() -> None:
    calls: list[str] = []

    def fake_embed(encoder: str, text: str) -> np.ndarray:
        calls.append(text)
        return _embedding(0.0)

    alternatives = alternative_embeddings("fake", UP, [UP, DOWN, DOWN], fake_embed)
    assert list(alternatives) == [DOWN] and calls == [DOWN]
    with pytest.raises(EvaluationError, match="bi-act"):
        alternative_embeddings(None, UP, [DOWN], fake_embed)
    with pytest.raises(EvaluationError, match="--instruction"):
        alternative_embeddings("fake", UP, [UP], fake_embed)


def _tiny_minilm_checkpoint(out: Path) -> Path:
    """A tiny Bi-VLA on the real offline encoder (the probe embeds its instructions)."""
    from eval_helpers import TINY

    from services.policy.configuration import PolicyConfig
    from services.policy.data.synthetic import SyntheticDabi
    from services.policy.processing import compute_stats
    from services.policy.training.config import TrainConfig
    from services.policy.training.loop import train

    config = PolicyConfig(variant="bi-vla", encoder="minilm", text_dim=384, **TINY)
    dataset = SyntheticDabi(size=2, chunk_size=config.chunk_size, image_size=(32, 18))
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    embeddings = {task: embed("minilm", task) for task in dataset.tasks}
    train(config, TrainConfig(steps=2, batch_size=2, save_every=2), dataset, stats, embeddings,
          out, progress=False)  # fmt: skip
    return out


@pytest.mark.slow
def test_bivla_probe_runs_a_lockstep_trial_and_reports_the_gaps(tmp_path: Path, capsys) -> None:
    torch.manual_seed(0)
    checkpoint = _tiny_minilm_checkpoint(tmp_path / "tiny")
    code = main(["probe", "--policy", str(checkpoint), "--task", "two-target", "--condition",
                 "up", "--seed", "3", "--time-limit", "0.5", "--json", "-"])  # fmt: skip
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["instruction"] == UP and report["queries"]
    assert set(report["queries"][0]["chunk_end"]) == {UP, DOWN}
    gap = report["gaps"][DOWN]
    assert len(gap["max"]) == 5 and max(gap["max"]) > 0.0  # FiLM + the language token differ


def test_bivla_probe_refuses_a_bi_act_checkpoint(tiny_bi_act: Path, capsys) -> None:
    code = main(["probe", "--policy", str(tiny_bi_act), "--task", "two-target", "--condition",
                 "up"])  # fmt: skip
    assert code != 0
    assert "bi-act" in capsys.readouterr().err
