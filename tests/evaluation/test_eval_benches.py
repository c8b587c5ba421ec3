"""The runtimes on real observations, and the chunk and eval benchmarks end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.evaluation.bench import measure_mode
from services.evaluation.roundtrip import measure, real_observation
from services.policy.inference import Policy
from services.policy.runtime.backends import EQUIVALENCE_TOL

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "checkpoints" / "bi-vla-default"


@pytest.mark.slow
@pytest.mark.parametrize(("task", "condition"), [("two-target", "up"), ("two-source", "down")])
def test_openvino_gives_the_shipped_policys_chunks_on_the_robots_observations(
    task: str, condition: str
) -> None:
    eager = Policy.load(SHIPPED, runtime="torch")
    fast = Policy.load(SHIPPED, runtime="openvino")
    observation = real_observation(eager, task, condition, seed=7)
    later = observation.replace(follower=observation.follower + 0.05)  # off the demo's states
    for obs in (observation, later):
        difference = fast.predict(obs).actions - eager.predict(obs).actions
        assert np.abs(difference / eager.stats.action_std).max() < EQUIVALENCE_TOL


@pytest.mark.slow
@pytest.mark.network
def test_the_chunk_bench_breaks_the_round_trip_down(tiny_bi_act: Path) -> None:
    report = measure(tiny_bi_act, "two-target", ["openvino"], iterations=3)["openvino"]
    assert set(report["parts_ms"]) == {
        "encode_observation", "decode_observation", "jpeg_decode", "preprocess", "model",
        "encode_chunk", "decode_chunk",
    }  # fmt: skip
    assert all(value > 0 for value in report["parts_ms"].values())
    assert report["round_trip_ms"] > report["parts_ms"]["model"]
    assert report["zenoh_and_queues_ms"] == pytest.approx(
        report["round_trip_ms"] - report["parts_sum_ms"], abs=1e-2
    )


@pytest.mark.slow
def test_the_eval_bench_runs_each_mode_on_a_worker(
    tiny_bi_act: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    result = measure_mode(tiny_bi_act, "two-target", 4, 0, runtime="openvino", batch=2)
    assert not any(tmp_path.iterdir())  # no videos, no report: a bench writes nothing
    assert result["trials"] == 4 and not result["failures"]
    assert result["trials_per_minute"] > 0
    assert set(result["outcomes"]) == {"up:0", "up:1", "down:0", "down:1"}
