"""Where a training step's time goes: ``bivla bench policy --profile``.

A step is cut into the parts the training loop runs, each timed on the wall clock (ms per step,
median over the timed steps): ``data`` (fetching and decoding the batch's samples), ``batch``
(collate: stacking and normalising, then the augmentations), the forward and the backward pass
of each top-level part of the model (``backbone`` (FiLM modulation included), ``film`` (the
generator of gamma/beta), ``image_proj``, ``cvae_encoder``, ``transformer_encoder``,
``transformer_decoder``; the glue between them is ``forward.other`` / ``backward.other``),
``loss`` and ``optimizer`` (gradient clipping and the AdamW step). With a per-frame feature
cache (``frozen_blocks`` > 0, as ``bivla train`` runs it) ``features`` is its lookup (and the
lower trunk of the frames it has not met yet), and the backbone's parts are the upper trunk
only; with a bf16 ``dtype`` the forward pass runs under autocast, as in training. Module times
come from forward and backward hooks; a hook costs a few microseconds, so ``total`` is a
little above an unhooked step. A module's backward hook fires only when its inputs need a
gradient, so the profiled batch's inputs are marked as needing one (their gradients, e.g. of
the images, cost a little extra); the FiLM generator returns a list, which backward hooks
cannot follow: its backward (one linear map) is in ``backward.other``.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from services.policy.data.samples import collate
from services.policy.modeling.act import BiVLAModel, act_loss
from services.policy.processing import NormStats
from services.policy.training.augmentation import augment
from services.policy.training.config import TrainConfig
from services.policy.training.feature_cache import LowerFeatureCache

NO_BACKWARD_HOOK = frozenset({"film"})
PART_MODULES: Mapping[str, str] = {
    "backbone": "backbone", "film": "film", "image_proj": "image_proj",
    "cvae_encoder": "vae", "transformer_encoder": "encoder", "transformer_decoder": "decoder",
}  # fmt: skip
"""Profile name -> attribute of :class:`BiVLAModel` (absent ones, e.g. Bi-ACT's film, skipped)."""


class PartTimer:
    """Forward and backward wall time of named modules, accumulated per step (s)."""

    def __init__(self, modules: Mapping[str, nn.Module]) -> None:
        self.times: dict[str, float] = defaultdict(float)
        self._started: dict[str, float] = {}
        self._handles = []
        for name, module in modules.items():
            self._handles += [
                module.register_forward_pre_hook(self._start(f"forward.{name}")),
                module.register_forward_hook(self._stop(f"forward.{name}")),
            ]
            if name not in NO_BACKWARD_HOOK:
                self._handles += [
                    module.register_full_backward_pre_hook(self._start(f"backward.{name}")),
                    module.register_full_backward_hook(self._stop(f"backward.{name}")),
                ]

    def _start(self, key: str) -> Callable[..., None]:
        def hook(*_: Any) -> None:
            self._started[key] = time.perf_counter()

        return hook

    def _stop(self, key: str) -> Callable[..., None]:
        def hook(*_: Any) -> None:
            started = self._started.pop(key, None)
            if started is not None:
                self.times[key] += time.perf_counter() - started

        return hook

    def take(self) -> dict[str, float]:
        """The times since the last call, and start again."""
        times, self.times = dict(self.times), defaultdict(float)
        return times

    def close(self) -> None:
        for handle in self._handles:
            handle.remove()


@contextmanager
def _timed(into: dict[str, float], key: str) -> Iterator[None]:
    start = time.perf_counter()
    yield
    into[key] = into.get(key, 0.0) + time.perf_counter() - start


def profile_steps(
    model: BiVLAModel,
    optimizer: torch.optim.Optimizer,
    fetch: Callable[[int], Sequence[Mapping[str, Any]]],
    stats: NormStats,
    embeddings: Mapping[str, np.ndarray] | None,
    train: TrainConfig,
    steps: int,
    *,
    cache: LowerFeatureCache | None = None,
    dtype: torch.dtype | None = None,
) -> dict[str, float]:
    """Median ms per part over ``steps`` steps (after one untimed); ``fetch(step)`` gives the
    step's samples. Also ``total`` and ``samples_per_s`` (of the median step).

    Args:
        cache: the per-frame cache of a model with frozen lower blocks
            (:func:`~services.policy.training.loop.feature_cache`), ``None`` without one.
        dtype: the forward pass's autocast dtype (``None``: float32).
    """
    modules = {n: getattr(model, a) for n, a in PART_MODULES.items() if getattr(model, a, None)}
    timer, rows = PartTimer(modules), []
    passes = _Passes(model, optimizer, stats, embeddings, train, timer, cache, dtype)
    model.train()
    try:
        for step in range(steps + 1):
            start = time.perf_counter()
            samples = fetch(step)
            data_s = time.perf_counter() - start
            row = passes.step(samples)
            row["data"], row["total"] = data_s, row["total"] + data_s
            if step:
                rows.append(row)
    finally:
        timer.close()
    keys = sorted({k for row in rows for k in row})
    report = {k: round(1e3 * float(np.median([r.get(k, 0.0) for r in rows])), 3) for k in keys}
    report["samples_per_s"] = round(train.batch_size / (report["total"] / 1e3), 2)
    return report


@dataclass
class _Passes:
    """One training step as the loop runs it, its parts timed (s)."""

    model: BiVLAModel
    optimizer: torch.optim.Optimizer
    stats: NormStats
    embeddings: Mapping[str, np.ndarray] | None
    train: TrainConfig
    timer: PartTimer
    cache: LowerFeatureCache | None
    dtype: torch.dtype | None

    def step(self, samples: Sequence[Mapping[str, Any]]) -> dict[str, float]:
        row: dict[str, float] = {}
        start = time.perf_counter()
        with _timed(row, "batch"):
            batch = self._batch(samples)
        if self.cache is not None:
            with _timed(row, "features"):
                batch.features = self.cache.features(samples, batch.images)
        for tensor in (batch.state, batch.images, batch.features, batch.text, batch.actions):
            if tensor is not None and tensor.is_floating_point():
                tensor.requires_grad_(True)  # so that every part's backward hook fires (doc)
        model, device = self.model, batch.state.device.type
        with _timed(row, "forward"):
            with torch.autocast(device, self.dtype or torch.bfloat16, enabled=bool(self.dtype)):
                pred, dist = model(batch)
        with _timed(row, "loss"):
            dist = None if dist is None else (dist[0].float(), dist[1].float())
            losses = act_loss(pred.float(), batch, dist, model.config.kl_weight)
        self.optimizer.zero_grad(set_to_none=True)
        with _timed(row, "backward"):
            losses["loss"].backward()
        with _timed(row, "optimizer"):
            if self.train.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), self.train.grad_clip)
            self.optimizer.step()
        row["total"] = time.perf_counter() - start
        return _with_parts(row, self.timer.take())

    def _batch(self, samples: Sequence[Mapping[str, Any]]) -> Any:
        batch = collate(samples, self.model.config, self.stats, self.embeddings,
                        torch.device("cpu"))  # fmt: skip
        return augment(batch, self.train)


def _with_parts(row: dict[str, float], parts: dict[str, float]) -> dict[str, float]:
    """``row`` with the module times and each pass's ``other`` (its glue)."""
    for phase in ("forward", "backward"):
        inner = sum(v for k, v in parts.items() if k.startswith(f"{phase}."))
        row[f"{phase}.other"] = row[phase] - inner
    row.update(parts)
    return row


def random_fetch(dataset: Any, batch_size: int, seed: int = 0) -> Callable[[int], list]:
    """``fetch(step)``: ``batch_size`` samples of ``dataset`` drawn at random (seeded)."""
    rng = np.random.default_rng(seed)

    def fetch(step: int) -> list[Mapping[str, Any]]:
        return [dataset[int(i)] for i in rng.integers(0, len(dataset), batch_size)]

    return fetch
