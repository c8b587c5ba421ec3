"""The weight average (EMA) of services/policy/training/averaging.py, alone and inside training."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from policy_helpers import fake_embeddings, tiny_config

from services.policy.checkpoint import load_checkpoint
from services.policy.data.synthetic import SyntheticDabi
from services.policy.errors import PolicyConfigError
from services.policy.processing import compute_stats
from services.policy.training.averaging import EMA_FOLDER, WeightAverage, warmup_decay
from services.policy.training.config import TrainConfig
from services.policy.training.loop import train


class _Net(torch.nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.linear = torch.nn.Linear(2, 1)
        self.norm = torch.nn.BatchNorm1d(1)


def _fill(net: _Net, value: float) -> None:
    with torch.no_grad():
        for p in net.parameters():
            p.fill_(value)
        net.norm.running_mean.fill_(value)
        net.norm.num_batches_tracked.fill_(int(value))


def test_warmup_follows_the_first_updates_then_caps_at_the_decay() -> None:
    assert warmup_decay(0.999, 1) == pytest.approx(2 / 11)
    assert warmup_decay(0.999, 10) == pytest.approx(11 / 20)
    assert warmup_decay(0.9, 10_000) == 0.9


def test_update_moves_the_average_by_one_minus_decay_buffers_included() -> None:
    net = _Net()
    _fill(net, 0.0)
    average = WeightAverage(net, decay=0.5, updates=100)  # past the warm-up: decay 0.5
    _fill(net, 4.0)
    average.update(net)
    assert torch.allclose(average.model.linear.weight, torch.full((1, 2), 2.0))
    assert float(average.model.norm.running_mean) == 2.0  # float buffers are averaged
    assert int(average.model.norm.num_batches_tracked) == 4  # integer ones are copied
    average.update(net)
    assert torch.allclose(average.model.linear.bias, torch.full((1,), 3.0))
    assert float(net.linear.bias.detach()) == 4.0  # the trained model is left as it is
    assert not any(p.requires_grad for p in average.model.parameters())


def test_decay_out_of_range_is_refused_naming_the_field() -> None:
    with pytest.raises(PolicyConfigError, match=r"ema_decay=1\.0"):
        TrainConfig(ema_decay=1.0)
    with pytest.raises(PolicyConfigError, match="decay=0"):
        WeightAverage(_Net(), decay=0.0)


def _fit(out: Path, steps: int, resume: bool = False) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    config = tiny_config()
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    args = TrainConfig(steps=steps, batch_size=2, lr=1e-3, save_every=2, ema_decay=0.9)
    train(config, args, dataset, stats, fake_embeddings(dataset.tasks), out, resume=resume,
          progress=False)  # fmt: skip


def test_training_saves_the_average_as_a_checkpoint_and_resume_continues_it(
    tmp_path: Path,
) -> None:
    _fit(tmp_path / "whole", steps=6)
    trained, averaged = (load_checkpoint(tmp_path / "whole" / p) for p in ("", EMA_FOLDER))
    assert averaged.step == trained.step == 6
    assert averaged.config == trained.config
    assert any(not torch.equal(averaged.weights[k], v) for k, v in trained.weights.items())
    _fit(tmp_path / "split", steps=4)
    _fit(tmp_path / "split", steps=6, resume=True)
    resumed = load_checkpoint(tmp_path / "split" / EMA_FOLDER)
    assert resumed.step == 6
    for key, value in averaged.weights.items():
        torch.testing.assert_close(resumed.weights[key], value, rtol=1e-5, atol=1e-6, msg=key)
