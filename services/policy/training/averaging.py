"""An exponential moving average (EMA) of a policy's weights during training.

At a constant learning rate with batch 8 the weights at any one step are a noisy iterate
(docs/experiments/2026-12-17-shipped-checkpoint-history.md, *How it got here*). An average
over the last ~1/(1 - decay) steps is the other standard way to damp that noise (Polyak
averaging; diffusion-policy and LeRobot trainers keep one). ``bivla train
--ema DECAY`` keeps one beside the trained weights and writes it as a second, complete
checkpoint folder ``OUT/ema`` that ``bivla eval --policy OUT/ema`` loads like any other.
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch

from services.policy.checkpoint import load_checkpoint
from services.policy.errors import CheckpointError, PolicyConfigError

EMA_FOLDER = "ema"
"""Sub-folder of a run's output that holds the averaged weights as a checkpoint."""


def warmup_decay(decay: float, updates: int) -> float:
    """The decay used for update number ``updates`` (1-based): ``min(decay, (1 + n) / (10 + n))``,
    so the first updates follow the weights closely instead of averaging in the random init."""
    return min(decay, (1.0 + updates) / (10.0 + updates))


class WeightAverage:
    """EMA of every floating-point parameter and buffer of ``model`` (BatchNorm running
    statistics included; integer buffers such as ``num_batches_tracked`` are copied).

    Args:
        model: the model being trained (not changed).
        decay: in (0, 1); the average spans about ``1 / (1 - decay)`` steps.
        updates: updates already folded in (a resumed run passes its step).
    """

    def __init__(self, model: torch.nn.Module, decay: float, updates: int = 0) -> None:
        if not 0.0 < decay < 1.0:
            raise PolicyConfigError(f"ema decay={decay}: must be in (0, 1)")
        self.decay = decay
        self.updates = updates
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """Fold the current weights of ``model`` into the average."""
        self.updates += 1
        weight = 1.0 - warmup_decay(self.decay, self.updates)
        mine, theirs = _floats(self.model), _floats(model)
        torch._foreach_lerp_(mine, theirs, weight)
        for ours, other in zip(self.model.buffers(), model.buffers(), strict=True):
            if not ours.is_floating_point():
                ours.copy_(other)

    def load(self, folder: Path) -> None:
        """Restore the average saved in ``folder`` (a resumed run); raises
        :class:`CheckpointError` if its weights do not fit the model."""
        ckpt = load_checkpoint(folder)
        try:
            self.model.load_state_dict(ckpt.weights)
        except RuntimeError as exc:
            raise CheckpointError(f"{folder}: averaged weights do not fit: {exc}") from exc
        self.updates = ckpt.step


def _floats(model: torch.nn.Module) -> list[torch.Tensor]:
    """Floating-point parameters and buffers, in a fixed order."""
    tensors = [*model.parameters(), *model.buffers()]
    return [t.data for t in tensors if t.is_floating_point()]


def start_average(
    model: torch.nn.Module, decay: float, out: Path, step: int
) -> WeightAverage | None:
    """The run's average (``None`` when ``decay`` is 0): restored from ``out/ema`` when a
    resumed run has one, else started from ``model`` as it is now."""
    if decay == 0.0:
        return None
    average = WeightAverage(model, decay, updates=step)
    if step > 0 and (out / EMA_FOLDER / "config.json").exists():
        average.load(out / EMA_FOLDER)
    return average
