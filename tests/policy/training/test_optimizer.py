"""The training optimizer: torch's fused AdamW, the same update as its per-tensor loop, and a
state saved by either resumes in the fused kernel."""

from __future__ import annotations

from pathlib import Path

import torch
from policy_helpers import tiny_config

from services.policy.checkpoint import load_training_state, save_training_state
from services.policy.modeling.act import BiVLAModel
from services.policy.training.config import TrainConfig
from services.policy.training.loop import make_optimizer


def _model() -> BiVLAModel:
    torch.manual_seed(0)
    return BiVLAModel(tiny_config(frozen_blocks=2)).train()


def _fake_gradients(model: BiVLAModel, seed: int) -> None:
    generator = torch.Generator().manual_seed(seed)
    for p in model.parameters():
        if p.requires_grad:
            p.grad = torch.randn(p.shape, generator=generator)


def test_the_fused_update_matches_the_per_tensor_loop() -> None:
    fused_model, loop_model = _model(), _model()
    fused = make_optimizer(fused_model, TrainConfig())
    start = {n: p.detach().clone() for n, p in fused_model.named_parameters()}
    twins = dict(loop_model.named_parameters())
    groups = [{k: v for k, v in g.items() if k != "fused"} for g in fused.param_groups]
    for group, ours in zip(groups, fused.param_groups, strict=True):
        group["params"] = [twins[n] for n in _names(fused_model, ours)]
    loop = torch.optim.AdamW(groups, foreach=False)
    assert fused.param_groups[0]["fused"] and not loop.param_groups[0]["fused"]
    assert [g["lr"] for g in fused.param_groups] == [1e-4, 1e-5]  # the backbone's own rate
    for step in range(5):
        for model, optimizer in ((fused_model, fused), (loop_model, loop)):
            _fake_gradients(model, step)
            optimizer.step()
    for (name, a), b in zip(fused_model.named_parameters(), loop_model.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7, msg=name)
    moved = [n for n, p in fused_model.named_parameters() if not torch.equal(p, start[n])]
    assert moved and all(dict(fused_model.named_parameters())[n].requires_grad for n in moved)


def test_a_state_saved_by_the_per_tensor_loop_resumes_fused(tmp_path: Path) -> None:
    model = _model()
    old = make_optimizer(model, TrainConfig())
    for group in old.param_groups:
        group["fused"] = None  # as a run before the fused kernel saved it
    _fake_gradients(model, 0)
    old.step()
    save_training_state(tmp_path, old, 1)
    resumed = make_optimizer(model, TrainConfig())
    assert load_training_state(tmp_path, resumed) == 1
    assert all(g["fused"] for g in resumed.param_groups)
    first = next(p for p in model.parameters() if p.requires_grad)
    torch.testing.assert_close(resumed.state[first]["exp_avg"], old.state[first]["exp_avg"])
    _fake_gradients(model, 1)
    resumed.step()  # the fused kernel takes the restored moments and step count


def _names(model: BiVLAModel, group: dict) -> list[str]:
    ids = {id(p): n for n, p in model.named_parameters()}
    return [ids[id(p)] for p in group["params"]]
